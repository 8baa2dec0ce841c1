"""Where the ALFRED data lives and how its folders are laid out.

The data root (the folder holding ``json_2.1.0/`` and ``layouts/``) is given explicitly
(``--alfred-root``), else read from the environment variable ``SLHSP_ALFRED`` at call time;
nothing is read at import. Trials are found by folder name, so a floor plan's trials can be
listed without parsing any json: ``json_2.1.0/<split>/<task>/<trial>/traj_data.json`` where
``<task>`` ends with the scene number (``pick_and_place_simple-Mug-None-Desk-301``); test splits
have ``json_2.1.0/<split>/<trial>/traj_data.json``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

ENV_VAR = "SLHSP_ALFRED"
JSON_DIR = "json_2.1.0"
LAYOUT_DIR = "layouts"
TRAJ_FILE = "traj_data.json"
PLAN_SPLITS: tuple[str, ...] = ("train", "valid_seen", "valid_unseen")
"""Splits whose trials carry an expert plan (and so can be replayed and turned into episodes)."""
TEST_SPLITS: tuple[str, ...] = ("tests_seen", "tests_unseen")
SPLITS: tuple[str, ...] = PLAN_SPLITS + TEST_SPLITS


class AlfredDataError(ValueError):
    """The ALFRED data root is missing or malformed."""


def resolve_root(alfred_root: str | Path | None = None) -> Path:
    """The ALFRED data root: ``alfred_root``, else ``$SLHSP_ALFRED``; a clear error otherwise."""
    if alfred_root is None or str(alfred_root) == "":
        alfred_root = os.environ.get(ENV_VAR) or None
    if alfred_root is None:
        raise AlfredDataError(
            f"no ALFRED data root: pass --alfred-root DIR or set {ENV_VAR}=DIR "
            f"(DIR holds {JSON_DIR}/ and {LAYOUT_DIR}/)"
        )
    root = Path(alfred_root).expanduser()
    if not (root / JSON_DIR).is_dir():
        raise AlfredDataError(f"{root}: not an ALFRED data root (no {JSON_DIR}/ folder)")
    return root


def check_split(split: str) -> str:
    """``split`` if it names an ALFRED split, else a clear error listing the splits."""
    if split not in SPLITS:
        raise AlfredDataError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    return split


@dataclass(frozen=True, order=True)
class TrialRef:
    """Where one trial lives: split, task folder ('' for test splits) and trial folder."""

    split: str
    task: str
    trial: str

    @property
    def key(self) -> str:
        """A readable unique id: ``split/task/trial`` (``split/trial`` for test splits)."""
        return "/".join(part for part in (self.split, self.task, self.trial) if part)

    def path(self, root: Path) -> Path:
        """The trial's ``traj_data.json`` under ``root``."""
        folder = root / JSON_DIR / self.split
        if self.task:
            folder = folder / self.task
        return folder / self.trial / TRAJ_FILE

    @property
    def scene_number(self) -> int | None:
        """The scene number written at the end of the task folder name (None for tests)."""
        tail = self.task.rsplit("-", 1)[-1]
        return int(tail) if tail.isdigit() else None


def list_trials(root: Path, split: str) -> list[TrialRef]:
    """Every trial of ``split`` under ``root``, sorted."""
    check_split(split)
    base = root / JSON_DIR / split
    if not base.is_dir():
        raise AlfredDataError(
            f"{base}: split folder not found (symbolic ALFRED rebuilds each scene from the "
            f"expert trials of its floor plan in {', '.join(PLAN_SPLITS)}: a data root needs all "
            "of them, whichever split is used)"
        )
    refs = []
    for first in sorted(base.iterdir()):
        if not first.is_dir():
            continue
        if (first / TRAJ_FILE).is_file():
            refs.append(TrialRef(split, "", first.name))
            continue
        for second in sorted(first.iterdir()):
            if (second / TRAJ_FILE).is_file():
                refs.append(TrialRef(split, first.name, second.name))
    return refs


def layout_path(root: Path, floor_plan: str, kind: str) -> Path:
    """The layout file ``layouts/<floor_plan>-<kind>`` (``layout.npy``, ``objects.json``, ...)."""
    return root / LAYOUT_DIR / f"{floor_plan}-{kind}"
