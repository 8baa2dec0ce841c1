"""The run folder: where each file of a run lives, how to write it and how to load the networks.

```
RUN/
  config.yaml        resolved configuration
  split.json         the sparse split: seg and ann trajectory ids, counts
  tokenizer.json     the text tokenizer (train text only)
  spaces.json        observation spec and action space the networks were built for
  separator/ skills/ prior/ describer/   one folder per trained stage (weights, logs)
  describer_spec/    T5 configuration and tokenizer of the describer
  boundary.json      the separator's boundary threshold and how it was chosen
  segments.json      the separator's boundaries of the unannotated set (segment stage)
  metrics.json       each stage's validation metrics
```

``load_models(run_dir)`` rebuilds every trained network of a run (used by the agent and by
evaluation); ``build_*`` make untrained ones from a configuration.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from transformers import PreTrainedTokenizerBase

from slhsp.config import Config, DataConfig, DescriberConfig, read_run_config
from slhsp.data.episode import Episode
from slhsp.data.text import load_tokenizer
from slhsp.envs.base import ActionSpace, ObservationSpec
from slhsp.envs.grounding import ObservationReader
from slhsp.envs.lexicon import Lexicon
from slhsp.envs.spec import EnvSpec, SeenArguments
from slhsp.models.describer import Describer
from slhsp.models.plan_describer import describer_class
from slhsp.models.planning import InstructionWriter
from slhsp.models.prior import SkillPrior
from slhsp.models.retrieval_describer import RetrievalDescriber
from slhsp.models.separator import Separator
from slhsp.models.skills import SkillModel
from slhsp.training import checkpoint
from slhsp.training.checkpoint import CheckpointError
from slhsp.training.trainer import (
    DONE,
    WEIGHTS,
    load_weights,
    stage_dir,
    stage_done,
    verify_weights,
    weights_problem,
)

CONFIG = "config.yaml"
SPLIT = "split.json"
TOKENIZER = "tokenizer.json"
SPACES = "spaces.json"
SEGMENTS = "segments.json"
BOUNDARY = "boundary.json"
METRICS = "metrics.json"
DESCRIBER_SPEC = "describer_spec"
NETWORK_STAGES = ("separator", "skills", "prior", "describer")


class RunError(RuntimeError):
    """A run folder lacks what a stage or the agent needs."""


@dataclass(frozen=True)
class Spaces:
    """The observation spec and action space of a run's environment."""

    observation: ObservationSpec
    action: ActionSpace

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready record."""
        spec, space = self.observation, self.action
        return {
            "observation": {
                "kind": spec.kind,
                "shape": list(spec.shape),
                "dtype": spec.dtype,
                "vocab_sizes": list(spec.vocab_sizes),
            },
            "action": {
                "actions": list(space.actions),
                "arguments": list(space.arguments),
                "interactions": sorted(space.interactions),
            },
        }

    @classmethod
    def from_json(cls, record: dict[str, Any]) -> Spaces:
        """Inverse of ``to_json``."""
        obs, act = record["observation"], record["action"]
        return cls(
            ObservationSpec(
                obs["kind"], tuple(obs["shape"]), obs["dtype"], tuple(obs["vocab_sizes"])
            ),
            ActionSpace(
                tuple(act["actions"]), tuple(act["arguments"]), frozenset(act["interactions"])
            ),
        )


def environment_spaces(env: str) -> Spaces:
    """The spaces of an environment, from its ``EnvSpec``."""
    from slhsp.registry import find_env

    try:
        spec = find_env(env)
    except ValueError as error:
        raise RunError(str(error)) from None
    return Spaces(spec.observation, spec.action)


def environment_spec(env: str, observation: ObservationSpec | None = None) -> EnvSpec | None:
    """The registered ``EnvSpec`` of ``env``; None where it is unknown, or where the run's
    ``observation`` (if given) is not the environment's own (synthetic or feature episodes)."""
    from slhsp.registry import find_env

    try:
        spec = find_env(env)
    except ValueError:
        return None
    return spec if observation is None or spec.observation == observation else None


def observation_reader(env: str, observation: ObservationSpec) -> ObservationReader | None:
    """The environment's observation in words (``EnvSpec.read_observation``), for a grounded
    describer; None where it has none, or where the run's observations are not the
    environment's own."""
    spec = environment_spec(env, observation)
    return spec.read_observation if spec is not None else None


def seen_arguments_reader(env: str, observation: ObservationSpec) -> SeenArguments | None:
    """The argument classes an observation shows (``EnvSpec.seen_arguments``); None where
    the environment has no such reading or the run's observations are not its own."""
    spec = environment_spec(env, observation)
    return spec.seen_arguments if spec is not None else None


def with_step_texts(episodes: Sequence[Episode], data: DataConfig) -> list[Episode]:
    """``episodes`` with the plan texts ``data.step_texts`` asks for: as stored
    (``annotations``), or the environment's templates (``EnvSpec.step_templates``)."""
    templates = step_templater(data)
    return list(episodes) if templates is None else [templates(e) for e in episodes]


def step_templater(data: DataConfig) -> Callable[[Episode], Episode] | None:
    """What gives each episode the plan texts ``data.step_texts`` asks for: None for the
    stored ones, else the environment's step templates (a RunError where it has none)."""
    from slhsp.registry import find_env

    if data.step_texts == "annotations":
        return None
    env = data.env
    templates = find_env(env).step_templates
    if templates is None:
        raise RunError(
            f"data.step_texts=templates: environment {env!r} has no step templates (alfred "
            "has them); set data.step_texts=annotations"
        )
    return templates


def environment_lexicon(env: str) -> Lexicon | None:
    """The environment's object names in its texts (``EnvSpec.lexicon``); None where it has
    none or is unknown."""
    spec = environment_spec(env)
    return spec.lexicon if spec is not None else None


def describer_from_spec(folder: Path, config: DescriberConfig) -> Describer | RetrievalDescriber:
    """An untrained describer of ``config.kind`` shaped as the saved one (load weights next)."""
    if config.kind == "retrieval":
        return RetrievalDescriber.from_spec(folder, config)
    return describer_class(config.history).from_spec(folder, config)


def attach_environment(
    describer: InstructionWriter, config: Config, observation: ObservationSpec
) -> None:
    """Give ``describer`` what it reads of the run's environment: its observations in words,
    its object names, and whether the plans name objects as templates do."""
    describer.observation_reader = observation_reader(config.data.env, observation)
    describer.lexicon = environment_lexicon(config.data.env)
    describer.names_objects = config.data.step_texts == "templates"


def write_json(path: Path, value: Any) -> None:
    """Write JSON atomically."""
    checkpoint.write_json(path, value)


def read_json(path: Path) -> Any:
    """Read a JSON file of the run (clear error when it is missing)."""
    if not path.is_file():
        raise RunError(f"{path}: missing; run the stage that writes it first")
    return checkpoint.read_json(path)


def update_metrics(run_dir: Path, stage: str, entry: dict[str, Any]) -> dict[str, Any]:
    """Replace one stage's entry of ``metrics.json`` (atomically) and return the whole file."""
    path = Path(run_dir) / METRICS
    with _metrics_lock(path):  # the describer's process may write its entry meanwhile
        metrics = checkpoint.read_json(path) if path.is_file() else {}
        metrics[stage] = entry
        write_json(path, metrics)
    return metrics


@contextlib.contextmanager
def _metrics_lock(path: Path) -> Iterator[None]:
    with (path.parent / f".{path.name}.lock").open("a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def stage_finished(run_dir: Path, stage: str, output_file: str | None = None) -> bool:
    """Whether ``stage`` finished in ``run_dir``: its entry in ``metrics.json`` and its weights
    (``stage_done``), or for a stage without weights the file it writes (``output_file``)."""
    path = Path(run_dir) / METRICS
    if not path.is_file():
        return False
    if output_file is None and not stage_done(Path(run_dir), stage):
        return False
    if output_file is not None and not (Path(run_dir) / output_file).is_file():
        return False
    try:
        return stage in checkpoint.read_json(path)
    except (ValueError, OSError):
        return False


def boundary_threshold(run_dir: Path, offline: bool = False) -> float:
    """The separator's boundary threshold chosen in the separator stage (``offline``: the one
    that segments D, its hindsight head's where it has one)."""
    record = read_json(Path(run_dir) / BOUNDARY)
    return float(
        record["segment_threshold"]
        if offline and "segment_threshold" in record
        else record["threshold"]
    )


def build_separator(config: Config, spaces: Spaces, vocab_size: int) -> Separator:
    """An untrained separator."""
    return Separator(
        spaces.observation, spaces.action, vocab_size, config.model, config.separator.hindsight
    )


def build_skills(config: Config, spaces: Spaces, vocab_size: int) -> SkillModel:
    """An untrained skill VAE."""
    return SkillModel(
        spaces.observation, spaces.action, vocab_size, config.model, config.skills.encoder_goal
    )


def build_prior(config: Config, vocab_size: int, spaces: Spaces) -> SkillPrior:
    """An untrained skill prior (reading the start observation if ``prior.observation``, the
    next instruction if ``prior.following``)."""
    observation = spaces.observation if config.prior.observation else None
    return SkillPrior(
        vocab_size, config.model, observation, config.prior.observation_dropout,
        config.prior.following,
    )  # fmt: skip


def require_stage(run_dir: Path, stage: str, needed_by: str) -> Path:
    """The weights of a finished stage, or a RunError saying which stage to run first."""
    if not stage_done(run_dir, stage):
        raise RunError(
            f"{run_dir}: {needed_by} needs the {stage!r} stage, which has not finished there; "
            f"run `slhsp train ... --out {run_dir} --stage {stage}` first"
        )
    try:
        verify_weights(run_dir, stage)
    except CheckpointError as error:
        raise RunError(f"{run_dir}: {error}") from None
    return stage_dir(run_dir, stage) / WEIGHTS


def repair_damaged(run_dir: Path, stages: Sequence[str], outputs: Mapping[str, str]) -> list[str]:
    """Unfinish the first stage of ``stages`` (pipeline order) whose weights are damaged and
    every finished stage after it (built on it), so that training runs exactly those again;
    ``outputs``: the file each weightless stage writes. Returns the stages unfinished."""
    damaged = next((i for i, s in enumerate(stages) if weights_problem(run_dir, s)), None)
    if damaged is None:
        return []
    undone = []
    metrics = checkpoint.read_json(run_dir / METRICS) if (run_dir / METRICS).is_file() else {}
    for stage in stages[damaged:]:
        folder = stage_dir(run_dir, stage)
        marker, output = folder / DONE, outputs.get(stage)
        if marker.is_file() or stage in metrics or (output and (run_dir / output).is_file()):
            undone.append(stage)
        marker.unlink(missing_ok=True)
        (folder / WEIGHTS).unlink(missing_ok=True)
        if output:
            (run_dir / output).unlink(missing_ok=True)
        metrics.pop(stage, None)
    if (run_dir / METRICS).is_file():
        write_json(run_dir / METRICS, metrics)
    return undone


@dataclass
class RunModels:
    """Every network of a run, loaded and in eval mode (None for a stage not trained)."""

    config: Config
    spaces: Spaces
    tokenizer: PreTrainedTokenizerBase
    separator: Separator | None
    skills: SkillModel | None
    prior: SkillPrior | None
    describer: InstructionWriter | None
    boundary_threshold: float = 0.5  # the separator stage's choice (boundary.json)


def load_models(
    run_dir: str | Path,
    device: str | torch.device = "cpu",
    stages: tuple[str, ...] = NETWORK_STAGES,
) -> RunModels:
    """Load the trained networks of ``stages`` from a run folder (the others must be absent)."""
    run_dir = Path(run_dir)
    if not (run_dir / CONFIG).is_file():
        raise RunError(f"{run_dir}: not a run folder (no {CONFIG})")
    config = read_run_config(run_dir / CONFIG)
    spaces = Spaces.from_json(read_json(run_dir / SPACES))
    tokenizer = load_tokenizer(run_dir / TOKENIZER)
    vocab = len(tokenizer)
    builders = {
        "separator": lambda: build_separator(config, spaces, vocab),
        "skills": lambda: build_skills(config, spaces, vocab),
        "prior": lambda: build_prior(config, vocab, spaces),
        "describer": lambda: describer_from_spec(run_dir / DESCRIBER_SPEC, config.describer),
    }
    loaded: dict[str, Any] = dict.fromkeys(NETWORK_STAGES)
    for stage in stages:
        weights = require_stage(run_dir, stage, "loading the run")
        model = builders[stage]()
        load_weights(model, weights)
        loaded[stage] = model.to(device).eval()
    if loaded["describer"] is not None:
        attach_environment(loaded["describer"], config, spaces.observation)
    threshold = boundary_threshold(run_dir) if (run_dir / BOUNDARY).is_file() else 0.5
    return RunModels(config, spaces, tokenizer, **loaded, boundary_threshold=threshold)


def dump(value: Any) -> str:
    """Compact JSON text (used for comparing records)."""
    return json.dumps(value, sort_keys=True)
