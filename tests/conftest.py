"""Shared fixtures: the one place tests find the ALFRED data (skipping when it is absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _alfred_root() -> Path | None:
    candidates = [os.environ.get("SLHSP_ALFRED"), str(REPO.parent / "shared" / "alfred")]
    for candidate in candidates:
        if candidate and (Path(candidate) / "json_2.1.0").is_dir():
            return Path(candidate)
    return None


@pytest.fixture(scope="session")
def alfred_root() -> Path:
    """The ALFRED json root; skips when neither SLHSP_ALFRED nor ../shared/alfred holds it."""
    root = _alfred_root()
    if root is None:
        pytest.skip(
            "ALFRED data not found: set SLHSP_ALFRED or place the release at ../shared/alfred "
            "(needs json_2.1.0/ and layouts/)"
        )
    return root
