"""On-disk episode store: one file per split, versioned, written atomically.

A store is a deflated zip archive in NumPy's ``.npz`` layout (read with ``allow_pickle=False``, so
loading never runs pickled code) holding:

- ``header``: UTF-8 JSON with the format name, schema version, environment, observation shape
  and dtype, one record per trajectory (id, offset, length) and one per episode (ids, goal,
  subtasks, environment info);
- ``observations``, ``actions``, ``action_args``: every trajectory's steps, concatenated.

Episodes that share a trajectory (ALFRED annotations of one trial) share its stored steps.
The file is written to a temporary name in the same folder and renamed into place, so a
reader never sees a half-written store; a truncated, foreign or other-version file fails with
an ``EpisodeStoreError`` naming the file.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from slhsp.data.episode import Episode, EpisodeError, Subtask

FORMAT_NAME = "slhsp-episodes"
SCHEMA_VERSION = 1
_ARRAYS = ("header", "observations", "actions", "action_args")
_FIXED_TIME = (1980, 1, 1, 0, 0, 0)


class EpisodeStoreError(RuntimeError):
    """A file cannot be read (or written) as an episode store."""


def save_episodes(path: str | Path, episodes: Sequence[Episode]) -> Path:
    """Write ``episodes`` to ``path`` atomically and return the path."""
    path = Path(path)
    if not episodes:
        raise EpisodeStoreError(f"{path}: refusing to write an empty episode store")
    header, observations, actions, action_args = _pack(path, episodes)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            _write_archive(
                stream,
                {
                    "header": np.frombuffer(json.dumps(header).encode("utf-8"), dtype=np.uint8),
                    "observations": observations,
                    "actions": actions,
                    "action_args": action_args,
                },
            )
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temp_name, 0o666 & ~_current_umask())
        os.replace(temp_name, path)
    except BaseException:
        Path(temp_name).unlink(missing_ok=True)
        raise
    return path


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_archive(stream: BinaryIO, arrays: dict[str, np.ndarray]) -> None:
    """A deflated ``.npz`` archive with fixed member timestamps: equal data, equal bytes."""
    with zipfile.ZipFile(stream, "w", allowZip64=True) as archive:
        for name, array in arrays.items():
            member = zipfile.ZipInfo(f"{name}.npy", date_time=_FIXED_TIME)
            member.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(member, "w", force_zip64=True) as out:
                np.lib.format.write_array(out, np.ascontiguousarray(array), allow_pickle=False)


def load_episodes(path: str | Path) -> list[Episode]:
    """Read every episode of the store at ``path``."""
    path = Path(path)
    header, arrays = _open(path)
    observations, actions, action_args = arrays
    trajectories = {}
    for record in header["trajectories"]:
        start, stop = record["offset"], record["offset"] + record["length"]
        trajectories[record["id"]] = (
            observations[start:stop],
            actions[start:stop],
            action_args[start:stop],
        )
    episodes = []
    for record in header["episodes"]:
        try:
            obs, acts, args = trajectories[record["trajectory_id"]]
            episodes.append(
                Episode(
                    env=header["env"],
                    episode_id=record["episode_id"],
                    trajectory_id=record["trajectory_id"],
                    goal=record["goal"],
                    observations=obs,
                    actions=acts,
                    action_args=args,
                    subtasks=tuple(Subtask(**s) for s in record["subtasks"]),
                    info=record["info"],
                )
            )
        except (KeyError, TypeError, EpisodeError) as error:
            raise EpisodeStoreError(f"{path}: corrupt episode record: {error}") from error
    return episodes


def read_header(path: str | Path) -> dict[str, Any]:
    """The store's header (format, version, env, observation spec, counts) without its arrays."""
    header, _ = _open(Path(path), arrays=False)
    return header


def _pack(
    path: Path, episodes: Iterable[Episode]
) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray]:
    episodes = list(episodes)
    env = episodes[0].env
    obs_shape = episodes[0].observations.shape[1:]
    obs_dtype = episodes[0].observations.dtype
    seen: dict[str, Episode] = {}
    trajectory_records = []
    episode_records = []
    episode_ids: set[str] = set()
    offset = 0
    for episode in episodes:
        if episode.env != env:
            raise EpisodeStoreError(f"{path}: mixes environments {env!r} and {episode.env!r}")
        if episode.observations.shape[1:] != obs_shape or episode.observations.dtype != obs_dtype:
            raise EpisodeStoreError(
                f"{path}: episode {episode.episode_id!r} has observations "
                f"{episode.observations.shape[1:]} {episode.observations.dtype}, "
                f"expected {obs_shape} {obs_dtype}"
            )
        if episode.episode_id in episode_ids:
            raise EpisodeStoreError(f"{path}: duplicate episode id {episode.episode_id!r}")
        episode_ids.add(episode.episode_id)
        first = seen.get(episode.trajectory_id)
        if first is None:
            seen[episode.trajectory_id] = episode
            trajectory_records.append(
                {"id": episode.trajectory_id, "offset": offset, "length": len(episode)}
            )
            offset += len(episode)
        elif not (
            np.array_equal(first.actions, episode.actions)
            and np.array_equal(first.action_args, episode.action_args)
        ):
            raise EpisodeStoreError(
                f"{path}: episodes {first.episode_id!r} and {episode.episode_id!r} share "
                f"trajectory {episode.trajectory_id!r} but not its actions"
            )
        episode_records.append(
            {
                "episode_id": episode.episode_id,
                "trajectory_id": episode.trajectory_id,
                "goal": episode.goal,
                "subtasks": [vars(s) for s in episode.subtasks],
                "info": dict(episode.info),
            }
        )
    unique = list(seen.values())
    header = {
        "format": FORMAT_NAME,
        "version": SCHEMA_VERSION,
        "env": env,
        "observation_shape": list(obs_shape),
        "observation_dtype": str(obs_dtype),
        "num_episodes": len(episode_records),
        "num_trajectories": len(trajectory_records),
        "num_steps": offset,
        "trajectories": trajectory_records,
        "episodes": episode_records,
    }
    observations = np.concatenate([e.observations for e in unique]).astype(obs_dtype, copy=False)
    actions = np.concatenate([e.actions for e in unique]).astype(np.int64, copy=False)
    action_args = np.concatenate([e.action_args for e in unique]).astype(np.int64, copy=False)
    return header, observations, actions, action_args


def _open(
    path: Path, arrays: bool = True
) -> tuple[dict[str, Any], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    if not path.is_file():
        raise EpisodeStoreError(f"{path}: no such episode store")
    try:
        with np.load(path, allow_pickle=False) as archive:
            missing = [name for name in _ARRAYS if name not in archive.files]
            if "header" in missing:
                raise EpisodeStoreError(f"{path}: not an slhsp episode store (no header)")
            header = _parse_header(path, archive["header"])
            if missing:
                raise EpisodeStoreError(f"{path}: episode store lacks {', '.join(missing)}")
            loaded = (
                tuple(archive[name] for name in _ARRAYS[1:])
                if arrays
                else (np.empty(0), np.empty(0), np.empty(0))
            )
    except EpisodeStoreError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as error:
        # (numpy's own message about pickled data would advise loading it unsafely)
        why = "" if "pickle" in str(error) else f": {error}"
        raise EpisodeStoreError(
            f"{path}: not a readable episode store (truncated, or not written by slhsp){why}; "
            "build it again with `slhsp data`"
        ) from None
    if arrays:
        _check_sizes(path, header, loaded)
    return header, loaded  # type: ignore[return-value]


def _parse_header(path: Path, raw: np.ndarray) -> dict[str, Any]:
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise EpisodeStoreError(f"{path}: episode store header is not valid JSON") from error
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise EpisodeStoreError(f"{path}: not an slhsp episode store")
    version = header.get("version")
    if version != SCHEMA_VERSION:
        raise EpisodeStoreError(
            f"{path}: episode store schema version {version}, this slhsp reads version "
            f"{SCHEMA_VERSION}; regenerate it with `slhsp data ...`"
        )
    return header


def _check_sizes(
    path: Path, header: dict[str, Any], arrays: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> None:
    observations, actions, action_args = arrays
    steps = header["num_steps"]
    if not (observations.shape[0] == actions.shape[0] == action_args.shape[0] == steps):
        raise EpisodeStoreError(
            f"{path}: header promises {steps} steps, arrays hold "
            f"{observations.shape[0]}/{actions.shape[0]}/{action_args.shape[0]}"
        )
    if list(observations.shape[1:]) != header["observation_shape"]:
        raise EpisodeStoreError(f"{path}: observation shape disagrees with its header")
