"""ALFRED's ``EnvSpec`` records: symbolic ALFRED (episodes from ALFRED's json, the simulator,
its navigators) and ``alfred-features`` (the same episodes with ALFRED's ResNet-18 frame
features as observations, :mod:`slhsp.envs.alfred.features`; training and offline evaluation
only, since the symbolic simulator renders no frames)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from slhsp.data.episode import Episode, Subtask
from slhsp.envs.base import Environment, ObservationSpec
from slhsp.envs.spec import DataRequest, EnvSpec, Log

SPLITS = ("train", "valid_seen", "valid_unseen")
NAVIGATORS = ("pose", "scene", "expert")
"""The "+nav" navigators (see :mod:`slhsp.envs.alfred.env`); ``pose`` is the default."""
FEATURES_OBSERVATION = ObservationSpec(kind="features", shape=(512, 7, 7), dtype="float16")
"""ALFRED's ResNet-18 map of the frame before each low action (``feat_conv.pt``)."""
ONLINE_ON_FEATURES = (
    "online evaluation on features needs a simulator that renders frames; the symbolic "
    "simulator does not — use --offline"
)


def _make(count: int, root: str | None, navigator: str) -> list[Environment]:
    from slhsp.envs.alfred.env import AlfredEnv
    from slhsp.envs.alfred.scene import SceneLibrary

    return list(AlfredEnv.many(count, SceneLibrary(root), navigator=navigator))


def _check(root: str | None) -> None:
    from slhsp.envs.alfred.paths import resolve_root

    resolve_root(root)


def _build(request: DataRequest, log: Log) -> list[str]:
    """The split's expert replayed in the simulator: settings ``limit`` (first N trials),
    ``skip_bad`` (skip unreadable trials; experiments do) and ``renavigation`` (``scene``: the
    ``scene`` navigator's paths in place of the expert's Go tos; ``perturbed``: each arrival
    knocked off its pose, and the way back)."""
    from slhsp.data.store import save_episodes
    from slhsp.envs.alfred.episodes import build_episodes

    settings = dict(request.settings)
    unknown = set(settings) - {"limit", "skip_bad", "renavigation"}
    if unknown:
        raise ValueError(
            "ALFRED data takes limit=N, skip_bad=true|false and renavigation=scene|perturbed, "
            f"not {', '.join(sorted(unknown))}"
        )
    log(f"data: building ALFRED {request.split} episodes into {request.out}")
    report = build_episodes(
        request.split, request.root, workers=request.workers or 2,
        limit=settings.get("limit"), skip_bad=bool(settings.get("skip_bad", True)),
        progress=request.progress, renavigation=str(settings.get("renavigation", "")),
    )  # fmt: skip
    if not report.episodes:
        raise ValueError(f"no episodes built for ALFRED split {request.split}")
    save_episodes(request.out, report.episodes, request.layout)
    summary = report.summary()
    return [f"{key}: {value}" for key, value in summary.items()] + [
        f"skipped {s.trial}: {s.error}" for s in report.skipped
    ]


def _features_make(count: int, root: str | None, navigator: str) -> list[Environment]:
    raise ValueError(ONLINE_ON_FEATURES)


def _features_check(root: str | None) -> None:
    """Called before online evaluation (its data check): there is no simulator of frames."""
    raise ValueError(ONLINE_ON_FEATURES)


def _features_build(request: DataRequest, log: Log) -> list[str]:
    """The split's episodes with ALFRED's ResNet-18 features: settings ``features`` (the
    features root; default ``$SLHSP_ALFRED_FEATURES``), ``limit`` and ``skip_bad``."""
    import os

    from slhsp.envs.alfred.features import FEATURES_ENV_VAR, build_feature_store

    settings = dict(request.settings)
    unknown = set(settings) - {"features", "limit", "skip_bad"}
    if unknown:
        raise ValueError(f"ALFRED feature data takes features=ROOT, limit=N and "
                         f"skip_bad=true|false, not {', '.join(sorted(unknown))}")  # fmt: skip
    features = settings.get("features") or os.environ.get(FEATURES_ENV_VAR)
    if not features:
        raise ValueError(
            f"no ALFRED features root for the {request.split} feature store: build it with "
            f"`slhsp data alfred --split {request.split} --features ROOT --out {request.out}`, "
            f"or set {FEATURES_ENV_VAR}=ROOT (the folder of ALFRED's json_feat_2.1.0/ download)"
        )
    log(f"data: building ALFRED {request.split} feature episodes into {request.out}")
    build = build_feature_store(
        request.split, request.out, str(features), request.root, workers=request.workers or 2,
        limit=settings.get("limit"), skip_bad=bool(settings.get("skip_bad", True)),
        progress=request.progress, layout=request.layout,
    )  # fmt: skip
    return [f"{key}: {value}" for key, value in build.summary().items()] + [
        f"skipped {s.trial}: {s.error}" for s in build.report.skipped
    ]


def _render(
    episode: Episode,
    actions: Sequence[tuple[int, int]],
    spans: Sequence[Subtask],
    title: str,
    out: Path,
    root: str | None,
) -> None:
    from slhsp.envs.alfred.env import trial_ref
    from slhsp.envs.alfred.render import render_trial
    from slhsp.envs.alfred.scene import SceneLibrary

    library = SceneLibrary(root)
    trial = library.trial(trial_ref(episode))
    scene = library.scene(trial.floor_plan)
    annotation = int(episode.info.get("annotation", 0))
    render_trial(scene, trial, out, annotation, actions, title, spans)


def _spec() -> EnvSpec:
    from slhsp.envs.alfred.actions import AFFORDANCES
    from slhsp.envs.alfred.env import ACTION_SPACE, OBSERVATION_SPEC
    from slhsp.envs.alfred.lexicon import LEXICON
    from slhsp.envs.alfred.mentions import named_class_ids
    from slhsp.envs.alfred.observed import (
        hides_in_reach,
        possible_actions,
        read_observation,
        seen_arguments,
        shows_in_reach,
    )
    from slhsp.envs.alfred.step_templates import step_templates

    settings: dict[str, Any] = {"skip_bad": True}
    return EnvSpec(
        name="alfred",
        description="symbolic ALFRED, rebuilt from ALFRED's trajectory json (needs its data)",
        observation=OBSERVATION_SPEC,
        action=ACTION_SPACE,
        make=_make,
        build_data=_build,
        splits=SPLITS,
        main_split="valid_unseen",
        task_splits=("valid_unseen", "valid_seen"),
        navigators=NAVIGATORS,
        check=_check,
        data_settings={split: settings for split in SPLITS},
        render=_render,
        read_observation=read_observation,
        lexicon=LEXICON,
        seen_arguments=seen_arguments,
        affordances=AFFORDANCES,
        possible_actions=possible_actions,
        named_arguments=named_class_ids,
        shows_in_reach=shows_in_reach,
        hides_in_reach=hides_in_reach,
        step_templates=step_templates,
    )


def _features_spec() -> EnvSpec:
    from dataclasses import replace

    from slhsp.envs.alfred.features import FEATURES_ENV

    return replace(
        ALFRED,
        name=FEATURES_ENV,
        description="ALFRED's expert episodes with its ResNet-18 frame features (feat_conv.pt; "
        "training and offline evaluation, no simulator)",
        observation=FEATURES_OBSERVATION,
        make=_features_make,
        build_data=_features_build,
        check=_features_check,
        read_observation=None,  # ResNet features have no words
        seen_arguments=None,  # nor object classes
        possible_actions=None,  # nor the agent's pitch and floor ahead
        shows_in_reach=None,  # nor what is in reach
        hides_in_reach=None,
    )


ALFRED = _spec()
ALFRED_FEATURES = _features_spec()
