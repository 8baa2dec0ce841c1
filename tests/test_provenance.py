"""The code version recorded beside results."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import slhsp
from slhsp.provenance import code_version


def test_the_version_and_in_a_checkout_its_commit() -> None:
    version = code_version()
    assert version["version"] == slhsp.__version__
    folder = Path(slhsp.__file__).resolve().parent
    inside = subprocess.run(["git", "-C", str(folder), "rev-parse", "HEAD"],
                            capture_output=True, text=True, check=False)  # fmt: skip
    if inside.returncode == 0:
        assert version["commit"] == inside.stdout.strip()
        assert re.fullmatch(r"[0-9a-f]{40}", version["commit"])
        assert isinstance(version["dirty"], bool)
    else:
        assert version["commit"] is None and version["dirty"] is None
