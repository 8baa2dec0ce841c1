"""Crash-safe files of a training stage: checkpoints, final weights and JSON markers.

Every write goes to a temporary file in the same folder, is flushed and fsynced, then renamed over
the target with ``os.replace`` (and the folder is fsynced), so a kill at any moment leaves either
the old file or the new one, never a torn one. Leftover temporary files from a killed write are
named ``<target>.tmp-<pid>`` and removed by :func:`remove_stale_temporaries`.

Checkpoints are ``torch.save`` files read back with ``torch.load(weights_only=True)``: they may
hold only tensors, numbers, strings, None and lists/tuples/dicts of these. Final weights are
safetensors files (shared tensors such as tied embeddings are stored once).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_model, save_model


class CheckpointError(RuntimeError):
    """A checkpoint, weights or marker file cannot be read or does not fit the model."""


def temporary_path(path: Path) -> Path:
    """The temporary file this process writes before renaming it to ``path``."""
    return path.with_name(f"{path.name}.tmp-{os.getpid()}")


@contextlib.contextmanager
def atomic_target(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path to write; on success it is fsynced and renamed to ``path``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = temporary_path(target)
    try:
        yield temporary
        _fsync_file(temporary)
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        raise
    _fsync_dir(target.parent)


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> None:
    """Call ``write(temporary_path)`` and atomically move the result to ``path``."""
    with atomic_target(path) as temporary:
        write(temporary)


def remove_stale_temporaries(folder: str | Path) -> None:
    """Delete the temporary files that killed writes left in ``folder``."""
    for stale in Path(folder).glob("*.tmp-*"):
        if stale.name.rpartition(".tmp-")[2].isdigit():
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Write a training state atomically (``torch.save`` format, loadable with weights_only)."""
    atomic_write(path, lambda temporary: torch.save(state, temporary))


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint` (``weights_only=True``, on CPU)."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for corrupt or foreign files
        raise CheckpointError(
            f"{path}: cannot read checkpoint ({error}); delete it to restart the stage"
        ) from error
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: not a training checkpoint (holds {type(state).__name__})")
    return state


def save_weights(model: torch.nn.Module, path: str | Path) -> None:
    """Write the model's full state dict as safetensors, atomically."""
    atomic_write(path, lambda temporary: save_model(model, str(temporary)))


def check_writable(folder: str | Path) -> None:
    """OSError (its reason first) unless files can be written into ``folder`` (created)."""
    folder = Path(folder)
    above = next((p for p in (folder, *folder.parents) if p.exists()), None)
    if above is not None and not above.is_dir():
        raise OSError(f"{above} is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".write-check-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as error:
        raise OSError(str(error.strerror or error)) from None


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_weights(model: torch.nn.Module, path: str | Path) -> None:
    """Load safetensors weights into ``model`` strictly; errors name the file and the keys."""
    file = Path(path)
    if not file.is_file():
        raise CheckpointError(f"{file}: weights file not found")
    device = next((p.device for p in model.parameters()), torch.device("cpu"))
    try:
        load_model(model, str(file), strict=True, device=str(device))
    except (RuntimeError, SafetensorError, OSError) as error:
        raise CheckpointError(
            f"{file}: weights do not fit {type(model).__name__}: {error}"
        ) from error


def write_json(path: str | Path, value: Any) -> None:
    """Write ``value`` as indented JSON, atomically."""
    text = json.dumps(value, indent=2, sort_keys=False)
    atomic_write(path, lambda temporary: temporary.write_text(text + "\n"))


def read_json(path: str | Path) -> Any:
    """Read a JSON file; a clear error names the file when it is not valid JSON."""
    try:
        return json.loads(Path(path).read_text())
    except json.JSONDecodeError as error:
        raise CheckpointError(f"{path}: not valid JSON ({error})") from error


def _fsync_file(path: Path) -> None:
    with open(path, "rb+") as handle:
        os.fsync(handle.fileno())


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # some file systems cannot fsync a directory
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
