"""The training stages of SLHSP, each runnable alone on a run folder (``training/run.py``).

``prepare_run`` loads the train episodes, applies the sparse split (written to ``split.json``)
and trains the tokenizer on train text only: the goals and instructions (human and plan form)
of every train episode. The vocabulary plays the part of t5-small's pretrained one in the
paper: it is fixed for a dataset, so every annotation setting shares it (and stages that read
no instruction are the same for every ann fraction); no network ever sees the instruction of
a trajectory outside the ann subset. Then, in order:

1. ``separator``: pi_se on the seg subset (boundaries, no instructions), class-weighted BCE;
   unless ``separator.threshold`` is set, ``holdout_percent`` of the seg trajectories are kept
   out of training to choose the boundary threshold with the best F1 (``boundary.json``):
   the class weighting moves probabilities up, the more so the rarer the boundaries.
2. ``segment``: the separator segments the unannotated set D (every train trajectory, goal
   and steps only; the last step always ends a subtask) -> ``segments.json``, with boundary
   scores against the ground truth the store still holds.
3. ``skills``: skill encoder + decoder on those segments (Algorithm 1, Eq. 5).
4. ``prior``: skill prior on the ann subset with q frozen (Algorithm 2, Eq. 6); q's posterior
   of every annotated segment is computed once, so only the prior runs while it trains.
5. ``describer``: T5 on the ann subset (goal + previous plan texts -> next plan text or
   end of plan).

A stage that needs an earlier one loads it from the run folder (a clear error names the stage
to run first); a finished stage (weights and its entry in ``metrics.json``) is skipped.
ALFRED stores hold about three annotations per trajectory: the skill VAE learns from each
trajectory once (``skills.one_per_trajectory``; q does not read the goal by default, so the
copies carry no extra information), while the prior and the describer use every annotation
(each has its own instruction text).

Under torchrun every rank runs the stages (the trainer splits each batch); rank 0 alone writes
the run files and computes validation metrics, the others wait for it.
"""

from __future__ import annotations

import math
import os
import resource
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from transformers import PreTrainedTokenizerBase

from slhsp.config import Config, StageConfig, read_run_config, save_config
from slhsp.data.episode import Episode
from slhsp.data.sparse import SparseSplit, sparse_split
from slhsp.data.store import load_episodes
from slhsp.data.text import encode_texts, load_tokenizer, save_tokenizer, train_tokenizer
from slhsp.envs.grounding import FAILED, TIMEOUT, expert_groundings
from slhsp.log import Log
from slhsp.log import info as log_info
from slhsp.machine import anonymous_memory_mb, torch_threads
from slhsp.methods import find_method
from slhsp.models.describer import Describer
from slhsp.models.plan_describer import PlanDescriber, describer_class
from slhsp.models.planning import InstructionWriter
from slhsp.models.prior import prior_inputs, prior_of_batch
from slhsp.models.retrieval_describer import RetrievalDescriber
from slhsp.models.separator import Separator, inverse_frequency_weights
from slhsp.training import distributed
from slhsp.training.concurrent import split_threads, start_describer
from slhsp.training.examples import (
    DescriberExample,
    PriorExample,
    SeparatorExample,
    SkillExample,
    check_env,
    check_observations,
    collate_prior,
    collate_separator,
    collate_skills,
    ends_of,
    start_observations,
    step_units,
    steps_of,
)
from slhsp.training.run import (
    BOUNDARY,
    CONFIG,
    DESCRIBER_SPEC,
    METRICS,
    SEGMENTS,
    SPACES,
    SPLIT,
    TOKENIZER,
    RunError,
    Spaces,
    attach_environment,
    boundary_threshold,
    build_prior,
    build_separator,
    build_skills,
    environment_spaces,
    read_json,
    repair_damaged,
    require_stage,
    stage_finished,
    update_metrics,
    with_step_texts,
    write_json,
)
from slhsp.training.segment import (
    boundary_scores,
    end_probabilities,
    ends_from_probabilities,
    predict_ends,
)
from slhsp.training.trainer import (
    TrainResult,
    derived_seed,
    fit,
    load_weights,
    seed_everything,
    write_unoptimised_stage,
)
from slhsp.training.validation import (
    decoder_metrics,
    describer_metrics,
    posterior_parameters,
    prior_kl,
    prior_means,
    separator_metrics,
)

STAGES = ("separator", "segment", "skills", "prior", "describer")
THRESHOLD_GRID = (*(round(0.05 * k, 2) for k in range(1, 20)), 0.97, 0.98, 0.99)
_HOLDOUT_STREAM = 2  # seeds the held-out seg trajectories apart from the split's own streams
EVAL_BATCH = 32
# settings whose change does not alter what a run trains (a run may be resumed with others)
_FREE_KEYS = ("trainer.", "agent.", "data.valid", "data.max_valid_episodes")


@dataclass
class Run:
    """A run folder with its data: configuration, spaces, train episodes, split, tokenizer."""

    config: Config
    folder: Path
    spaces: Spaces
    train: list[Episode]
    split: SparseSplit
    tokenizer: PreTrainedTokenizerBase
    ctx: distributed.Distributed
    valid_sources: dict[str, str | list[Episode]]
    log: Log = log_info
    renavigated: list[Episode] = field(default_factory=list)
    """``data.renavigated``: train trajectories with the navigator's paths (low level only)."""
    _valid: dict[str, list[Episode]] | None = None
    _text_ids: dict[str, tuple[int, ...]] = field(default_factory=dict)

    @property
    def device(self) -> torch.device:
        """Where the networks run."""
        return self.ctx.device

    @property
    def vocab_size(self) -> int:
        """Size of the run's tokenizer."""
        return len(self.tokenizer)

    def text_ids(self, text: str) -> tuple[int, ...]:
        """Token ids of a goal or instruction (cached)."""
        ids = self._text_ids.get(text)
        if ids is None:
            limit = self.config.model.max_text_tokens
            ids = self._text_ids[text] = tuple(encode_texts(self.tokenizer, [text], limit)[0])
        return ids

    def valid(self) -> dict[str, list[Episode]]:
        """The validation splits (loaded on first use, cut to ``data.max_valid_episodes``)."""
        if self._valid is None:
            limit = self.config.data.max_valid_episodes
            self._valid = {}
            for name, source in self.valid_sources.items():
                if isinstance(source, str | Path):
                    episodes = load_episodes(source)
                    check_env(episodes, self.config.data.env, f"data.valid.{name}")
                else:
                    episodes = source
                episodes = with_step_texts(
                    [e for e in episodes if e.is_annotated][:limit], self.config.data
                )
                check_observations(episodes, self.spaces.observation, f"data.valid.{name}")
                self._valid[name] = episodes
        return self._valid


def prepare_run(
    config: Config,
    folder: str | Path,
    train: Sequence[Episode] | None = None,
    valid: dict[str, str | list[Episode]] | None = None,
    spaces: Spaces | None = None,
    log: Log = log_info,
    record: bool = True,
) -> Run:
    """Load data, write (or check) config, spaces, split and tokenizer of a run folder.

    ``train``/``valid``/``spaces`` replace ``data.train``, ``data.valid`` and the environment's
    own spaces (tests and benchmarks pass episodes directly). ``record=False`` leaves the run's
    ``config.yaml`` as it is (a helper process of the run, with its own trainer settings).
    """
    folder = Path(folder)
    config = with_absolute_paths(config)  # the run folder works from any working directory
    if config.trainer.num_threads == 0 and not os.environ.get("OMP_NUM_THREADS"):
        # once per process: the cores other work leaves free (OMP_NUM_THREADS: the user's say)
        torch.set_num_threads(torch_threads(distributed.launched_world_size()))
    ctx = distributed.setup(config.trainer.device)
    if ctx.is_main:
        folder.mkdir(parents=True, exist_ok=True)
        _check_config(config, folder)
        method = find_method(config.method)
        undone = repair_damaged(folder, method.stages, method.output_files)
        if undone:
            log(f"{folder}: damaged weights: retraining {', '.join(undone)}")
    if train is None:
        if not config.data.train:
            raise RunError("data.train is empty: give the train episode store (data.train=PATH)")
        log(f"loading {config.data.train}")
        train = load_episodes(config.data.train)
        check_env(train, config.data.env, "data.train")
    train = with_step_texts(list(train)[: config.data.max_episodes], config.data)
    if not train:
        raise RunError("no train episodes")
    spaces = spaces or environment_spaces(config.data.env)
    check_observations(train, spaces.observation, "data.train")
    seed = config.data.split_seed if config.data.split_seed is not None else config.seed
    split = sparse_split(train, config.data.seg_percent, config.data.ann_percent, seed)
    if ctx.is_main and (record or not (folder / CONFIG).is_file()):
        save_config(config, folder / CONFIG)
        _write_or_check(folder / SPACES, spaces.to_json())
        record = {
            "summary": split.summary(train),
            "seg": sorted(split.seg),
            "ann": sorted(split.ann),
        }
        _write_or_check(folder / SPLIT, record)
        if not (folder / TOKENIZER).is_file():
            texts = [e.goal for e in train]
            for episode in train:
                for subtask in episode.subtasks:
                    texts += [subtask.instruction or "", subtask.plan_text or ""]
            save_tokenizer(train_tokenizer(texts, config.model.vocab_size), folder / TOKENIZER)
    distributed.barrier(ctx)
    tokenizer = load_tokenizer(folder / TOKENIZER)
    sources = valid if valid is not None else dict(config.data.valid)
    renavigated = _renavigated(config, train, spaces)
    run = Run(config, folder, spaces, train, split, tokenizer, ctx, sources, log, renavigated)
    run.valid()  # a missing, corrupt or foreign valid store fails now, before any training
    return run


def _renavigated(config: Config, train: Sequence[Episode], spaces: Spaces) -> list[Episode]:
    """The episodes of ``data.renavigated`` (none when unset), each of a train trajectory."""
    path = config.data.renavigated
    if not path:
        return []
    episodes = load_episodes(path)
    check_env(episodes, train[0].env, "data.renavigated")  # the train episodes' own
    episodes = with_step_texts(list(episodes), config.data)
    check_observations(episodes, spaces.observation, "data.renavigated")
    known = {e.trajectory_id for e in train}
    foreign = [e.episode_id for e in episodes if e.info.get("source_trajectory") not in known]
    if foreign:
        raise RunError(
            f"data.renavigated={path}: {len(foreign)} episodes renavigate no trajectory of "
            f"data.train (first: {foreign[0]!r}); build it from the same split with "
            "`slhsp data alfred --split SPLIT --renavigate`"
        )
    return episodes


def renavigated_annotated(run: Run) -> list[Episode]:
    """The renavigated episodes whose expert trajectory is in the ann subset."""
    return [e for e in run.renavigated if e.info["source_trajectory"] in run.split.ann]


def in_ann_subset(run: Run, episode: Episode) -> bool:
    """Whether ``episode``'s trajectory, or the expert trajectory it renavigates, is in the
    ann subset."""
    ann = run.split.ann
    return episode.trajectory_id in ann or episode.info.get("source_trajectory") in ann


def with_absolute_paths(config: Config) -> Config:
    """``config`` with its episode stores as absolute paths (relative ones: from here)."""
    data = config.data
    absolute = {
        "train": str(Path(data.train).resolve()) if data.train else data.train,
        "renavigated": str(Path(data.renavigated).resolve()) if data.renavigated else "",
        "valid": {name: str(Path(path).resolve()) for name, path in data.valid.items()},
    }
    return config.model_copy(update={"data": data.model_copy(update=absolute)})


def config_changes(config: Config, folder: Path) -> list[str]:
    """``key: old -> new`` for each setting of ``config`` that the run in ``folder`` was made
    with otherwise (none where it has no config yet; evaluation and trainer settings free)."""
    path = folder / CONFIG
    if not path.is_file():
        return []
    stored, wanted = flat_settings(read_run_config(path)), flat_settings(config)
    return setting_changes(stored, wanted, lambda key: not key.startswith(_FREE_KEYS))


def _check_config(config: Config, folder: Path) -> None:
    path = folder / CONFIG
    changed = config_changes(config, folder)
    if changed:
        raise RunError(
            f"{path}: this run folder was made with another configuration ({'; '.join(changed)}); "
            "use a new --out folder or the same settings"
        )


def flat_settings(config: Config) -> dict[str, Any]:
    """``config`` as dotted keys -> values, with its episode stores as absolute paths."""
    return _flatten(with_absolute_paths(config).model_dump(mode="json"))


def setting_changes(
    stored: dict[str, Any], wanted: dict[str, Any], selected: Callable[[str], bool]
) -> list[str]:
    """``key: old -> new`` for each ``selected`` key whose value differs (flat settings)."""
    keys = [*wanted, *(key for key in stored if key not in wanted)]
    return [
        f"{key}: {stored.get(key)!r} -> {wanted.get(key)!r}"
        for key in keys
        if selected(key) and stored.get(key) != wanted.get(key)
    ]


def _flatten(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _write_or_check(path: Path, record: Any) -> None:
    if path.is_file():
        if read_json(path) != record:
            raise RunError(f"{path}: differs from what this configuration and data give")
        return
    write_json(path, record)


def run_stages(
    config: Config,
    folder: str | Path,
    stages: Sequence[str] = STAGES,
    train: Sequence[Episode] | None = None,
    valid: dict[str, str | list[Episode]] | None = None,
    spaces: Spaces | None = None,
    log: Log = log_info,
    record: bool = True,
) -> dict[str, Any]:
    """Prepare the run and run ``stages`` in pipeline order; returns ``metrics.json``.

    With ``trainer.parallel_describer`` the describer trains in a second process meanwhile
    (:mod:`slhsp.training.concurrent`) where that can help: data from the config's stores, one
    process, a CPU, two or more threads, and other stages to train.
    """
    unknown = [s for s in stages if s not in STAGES]
    if unknown:
        raise ValueError(f"unknown stage(s) {unknown}; stages: {', '.join(STAGES)}")
    started = time.perf_counter()
    run = prepare_run(config, folder, train, valid, spaces, log, record)
    beside = None
    if _parallel_describer(run, stages, given_data=train is not None or valid is not None):
        threads, child_threads = split_threads(_threads(run))
        log(f"describer: training in a second process ({child_threads} thread(s)) beside "
            f"the other stages ({threads})")  # fmt: skip
        beside = start_describer(run.config, run.folder, child_threads)
        torch.set_num_threads(threads)
        trainer = run.config.trainer.model_copy(update={"num_threads": threads})
        run.config = run.config.model_copy(update={"trainer": trainer})  # fit sets its threads
        stages = [s for s in stages if s != "describer"]
    try:
        for stage in STAGES:
            if stage in stages:
                STAGE_FUNCTIONS[stage](run)
        if beside is not None:
            beside.wait()
    finally:
        if beside is not None:
            beside.stop()
        distributed.teardown(run.ctx)
    names = ", ".join(s for s in STAGES if s in stages or (s == "describer" and beside))
    log(f"stages {names} done in {time.perf_counter() - started:.0f} s")
    path = run.folder / METRICS
    return read_json(path) if path.is_file() else {}


def _parallel_describer(run: Run, stages: Sequence[str], given_data: bool) -> bool:
    outputs = find_method(run.config.method).output_files
    others = [s for s in stages if s != "describer" and not finished(run, s, outputs.get(s))]
    return (
        run.config.trainer.parallel_describer
        and run.config.describer.kind == "t5"  # retrieval takes seconds
        and "describer" in stages
        and bool(others)
        and not finished(run, "describer")
        and not given_data
        and run.ctx.world_size == 1
        and run.device.type == "cpu"
        and _threads(run) >= 2
    )


def _threads(run: Run) -> int:
    """The torch threads the run's stages get (``trainer.num_threads``, else the process's)."""
    return run.config.trainer.num_threads or torch.get_num_threads()


# ---- helpers ---------------------------------------------------------------------------------


@dataclass
class StageJob:
    """What ``fit`` needs for one training stage (also used by the throughput benchmark)."""

    name: str
    model: Any
    loss_fn: Callable[[Any, Any], Any]
    dataset: list[Any]
    collate: Callable[[list[Any]], Any]
    optim: StageConfig
    units: Callable[[Any], int] | None = step_units  # timesteps (None: the loss's unit count)

    @property
    def lengths(self) -> list[int]:
        """Example lengths (for length bucketing)."""
        return [len(e) for e in self.dataset]

    def fit(self, run: Run) -> TrainResult:
        """Train (or reload, if finished) the stage in the run folder."""
        return fit(
            self.name, self.model, self.loss_fn, self.dataset, self.collate, self.optim,
            run.config.trainer, run.folder, run.config.seed, lengths=self.lengths,
            count_units=self.units,
        )  # fmt: skip


def seed_initialisation(run: Run, stage: str) -> None:
    """Seed the generators from (run seed, stage) before a network is built, so its initial
    weights do not depend on what the process did before (a stage run alone, or in a sweep
    after other runs, trains alike)."""
    seed_everything(derived_seed(run.config.seed, zlib.crc32(stage.encode())), run.device)


def finished(run: Run, stage: str, output_file: str | None = None) -> bool:
    """Whether ``stage`` finished in the run (:func:`~slhsp.training.run.stage_finished`)."""
    return stage_finished(run.folder, stage, output_file)


def record_stage(run: Run, stage: str, started: float, metrics: dict[str, Any]) -> None:
    """Add time and peak memory, write the stage's metrics (rank 0) and wait for it."""
    if run.ctx.is_main:
        metrics["time_s"] = round(time.perf_counter() - started, 1)
        metrics["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
        anonymous = anonymous_memory_mb()  # RSS also counts a memory-mapped store's pages
        if anonymous is not None:
            metrics["rss_anon_mb"] = anonymous
        update_metrics(run.folder, stage, metrics)
        run.log(f"{stage}: {_brief(metrics)}")
    distributed.barrier(run.ctx)


def _brief(metrics: dict[str, Any], depth: int = 0) -> str:
    parts = []
    for key, value in metrics.items():
        if isinstance(value, dict):
            parts.append(f"{key}: {{{_brief(value, depth + 1)}}}")
        elif isinstance(value, float) and "/" not in key:
            parts.append(f"{key} {value:.4g}")
    return ", ".join(parts)


def one_per_trajectory(episodes: Sequence[Episode]) -> list[Episode]:
    """The first episode of each trajectory, in order."""
    seen: set[str] = set()
    kept = []
    for episode in episodes:
        if episode.trajectory_id not in seen:
            seen.add(episode.trajectory_id)
            kept.append(episode)
    return kept


def _load(run: Run, stage: str, model: torch.nn.Module, needed_by: str) -> torch.nn.Module:
    load_weights(model, require_stage(run.folder, stage, needed_by))
    return model.to(run.device).eval()


def _per_split(run: Run, metrics_of: Callable[[list[Episode]], dict[str, Any]]) -> dict[str, Any]:
    if not run.ctx.is_main:
        return {}
    return {name: metrics_of(episodes) for name, episodes in run.valid().items() if episodes}


# ---- 1. separator ----------------------------------------------------------------------------


def separator_stage(run: Run) -> None:
    """Train pi_se on the seg subset and score its boundaries on the validation splits."""
    if finished(run, "separator"):
        return
    started = time.perf_counter()
    training, held_out = separator_episodes(run)
    job = separator_job(run, training)
    job.fit(run)
    model = job.model.to(run.device).eval()
    if run.ctx.is_main:
        choice = choose_threshold(run, model, held_out)
        write_json(run.folder / BOUNDARY, choice)
    distributed.barrier(run.ctx)
    threshold = boundary_threshold(run.folder)
    late = boundary_threshold(run.folder, offline=True) if model.hindsight is not None else None
    metrics = _per_split(
        run,
        lambda eps: separator_metrics(
            model, eps, run.text_ids, threshold, EVAL_BATCH, run.device, late
        ),
    )
    metrics["threshold"] = threshold
    metrics["train_episodes"] = len(job.dataset)
    metrics["held_out_episodes"] = len(held_out)
    metrics["class_weights"] = [round(float(w), 4) for w in model.class_weights]
    record_stage(run, "separator", started, metrics)


def separator_episodes(run: Run) -> tuple[list[Episode], list[Episode]]:
    """The seg subset split into training episodes and the trajectories held out to choose the
    boundary threshold (none when ``separator.threshold`` is set or seg has one trajectory)."""
    cfg = run.config.separator
    episodes = run.split.segmented(run.train)
    if not episodes:
        raise RunError("the seg subset is empty: raise data.seg_percent")
    trajectories = sorted({e.trajectory_id for e in episodes})
    count = math.ceil(len(trajectories) * cfg.holdout_percent / 100.0)
    if cfg.threshold is not None or len(trajectories) < 2 or count == 0:
        return episodes, []
    count = min(count, len(trajectories) - 1)
    order = np.random.default_rng([run.config.seed, _HOLDOUT_STREAM]).permutation(len(trajectories))
    held = {trajectories[i] for i in order[:count]}
    return (
        [e for e in episodes if e.trajectory_id not in held],
        [e for e in episodes if e.trajectory_id in held],
    )


def choose_threshold(run: Run, separator: Separator, held_out: list[Episode]) -> dict[str, Any]:
    """The configured threshold, or the one with the best boundary F1 on held-out episodes."""
    fixed = run.config.separator.threshold
    if fixed is not None or not held_out:
        return {"threshold": fixed if fixed is not None else 0.5, "source": "config"}
    examples = [SeparatorExample(**steps_of(e), goal=run.text_ids(e.goal)) for e in held_out]
    truth = [ends_of(e) for e in held_out]
    choice = _best_threshold(separator, examples, truth, run.device, hindsight=False)
    record: dict[str, Any] = {
        "threshold": choice["threshold"],
        "source": "held-out seg trajectories",
        "episodes": len(held_out),
        "f1": choice["f1"],
        "f1_at_0.5": choice["f1_at_0.5"],
    }
    if separator.hindsight is not None:
        late = _best_threshold(separator, examples, truth, run.device, hindsight=True)
        record.update(segment_threshold=late["threshold"], segment_f1=late["f1"])
    return record


def _best_threshold(
    separator: Separator,
    examples: list[SeparatorExample],
    truth: list[tuple[int, ...]],
    device: torch.device,
    hindsight: bool,
) -> dict[str, float]:
    """The grid threshold with the best boundary F1 (ties: nearest 0.5), its F1 and 0.5's."""
    probabilities = end_probabilities(separator, examples, EVAL_BATCH, device, hindsight=hindsight)
    scores = {
        float(t): boundary_scores([ends_from_probabilities(p, t) for p in probabilities], truth)
        for t in THRESHOLD_GRID
    }
    best = max(scores, key=lambda t: (scores[t]["f1"], -abs(t - 0.5)))
    return {"threshold": best, "f1": scores[best]["f1"], "f1_at_0.5": scores[0.5]["f1"]}


def separator_job(run: Run, episodes: Sequence[Episode] | None = None) -> StageJob:
    """pi_se, its loss and its examples: seg episodes with boundaries, no instructions."""
    cfg = run.config
    if episodes is None:
        episodes = separator_episodes(run)[0]
    if cfg.separator.one_per_trajectory:
        episodes = one_per_trajectory(episodes)
    examples = [
        SeparatorExample(**steps_of(e), goal=run.text_ids(e.goal), labels=e.boundaries())
        for e in episodes
    ]
    seed_initialisation(run, "separator")
    model = build_separator(cfg, run.spaces, run.vocab_size)
    model.class_weights.copy_(inverse_frequency_weights(e.labels for e in examples))
    return StageJob("separator", model, _separator_loss, examples, collate_separator, cfg.separator)


def _separator_loss(model: Separator, batch: dict[str, torch.Tensor]) -> Any:
    return model.training_loss(batch)


# ---- 2. segment ------------------------------------------------------------------------------


def unannotated_set(run: Run) -> list[Episode]:
    """D: every train episode (and renavigated one) with goal and steps only (one per
    trajectory by default)."""
    episodes = run.split.unannotated([*run.train, *run.renavigated])
    return one_per_trajectory(episodes) if run.config.skills.one_per_trajectory else episodes


def segment_stage(run: Run) -> None:
    """Segment D with the separator; write ``segments.json`` and boundary scores."""
    if finished(run, "segment", SEGMENTS):
        return
    started = time.perf_counter()
    cfg = run.config
    if run.ctx.is_main:
        separator = _load(
            run, "separator", build_separator(cfg, run.spaces, run.vocab_size), "segmenting D"
        )
        episodes = unannotated_set(run)
        examples = [SeparatorExample(**steps_of(e), goal=run.text_ids(e.goal)) for e in episodes]
        progress = "segment" if cfg.trainer.progress else None
        threshold = boundary_threshold(run.folder, offline=True)
        hindsight = separator.hindsight is not None
        ends = predict_ends(
            separator, examples, threshold, EVAL_BATCH, run.device, progress, hindsight
        )
        write_json(
            run.folder / SEGMENTS,
            {
                "threshold": threshold,
                "ends": {e.episode_id: list(p) for e, p in zip(episodes, ends, strict=True)},
            },
        )
        truth = {e.episode_id: ends_of(e) for e in [*run.train, *run.renavigated]}
        seg = run.split.seg
        unseen = [i for i, e in enumerate(episodes) if e.trajectory_id not in seg]
        metrics: dict[str, Any] = {
            "episodes": len(episodes),
            "segments": int(sum(len(p) for p in ends)),
            "true_segments": int(sum(len(truth[e.episode_id]) for e in episodes)),
            "all": boundary_scores(ends, [truth[e.episode_id] for e in episodes]),
            "outside_seg": boundary_scores(
                [ends[i] for i in unseen], [truth[episodes[i].episode_id] for i in unseen]
            ),
            "outside_seg_tol1": boundary_scores(
                [ends[i] for i in unseen], [truth[episodes[i].episode_id] for i in unseen], 1
            ),
        }
        renavigated = [i for i, e in enumerate(episodes) if e.info.get("source_trajectory")]
        if renavigated:
            metrics["renavigated"] = boundary_scores(
                [ends[i] for i in renavigated], [truth[episodes[i].episode_id] for i in renavigated]
            )
    else:
        metrics = {}
    record_stage(run, "segment", started, metrics)


def predicted_segments(run: Run) -> list[SkillExample]:
    """Skill examples of D with the separator's boundaries (from ``segments.json``)."""
    path = run.folder / SEGMENTS
    if not path.is_file():
        raise RunError(
            f"{path}: missing; the skills stage needs the segment stage "
            f"(`slhsp train ... --out {run.folder} --stage segment`)"
        )
    ends = read_json(path)["ends"]
    use_goal = run.config.skills.encoder_goal
    examples = []
    for episode in unannotated_set(run):
        if episode.episode_id not in ends:
            raise RunError(f"{path}: no boundaries for episode {episode.episode_id!r}")
        goal = run.text_ids(episode.goal) if use_goal else ()
        examples.append(
            SkillExample(**steps_of(episode), ends=tuple(ends[episode.episode_id]), goal=goal)
        )
    return examples


# ---- 3. skills -------------------------------------------------------------------------------


def skills_stage(run: Run) -> None:
    """Learn the skill VAE on D's predicted segments (Algorithm 1)."""
    if finished(run, "skills"):
        return
    started = time.perf_counter()
    examples = predicted_segments(run)
    job = skills_job(run, examples)
    job.fit(run)
    model = job.model.to(run.device).eval()
    metrics = _per_split(run, lambda eps: {"z_from_q": _decoder(run, model, eps, None)})
    metrics["train_trajectories"] = len(examples)
    metrics["train_segments"] = int(sum(len(e.ends) for e in examples))
    record_stage(run, "skills", started, metrics)


def skills_job(run: Run, examples: list[SkillExample]) -> StageJob:
    """The skill VAE, the negative ELBO of Eq. 5 and the segmented trajectories of D."""
    cfg = run.config
    seed_initialisation(run, "skills")
    model = build_skills(cfg, run.spaces, run.vocab_size)
    beta, estimator, dropout = cfg.skills.beta, cfg.skills.kl_estimator, cfg.skills.skill_dropout

    def loss(m: Any, batch: dict[str, torch.Tensor]) -> Any:
        return m.loss(batch, beta, estimator, dropout)

    return StageJob("skills", model, loss, examples, collate_skills, cfg.skills)


def _decoder(run: Run, skills: Any, episodes: list[Episode], means: Any) -> dict[str, float]:
    if run.config.skills.encoder_goal and means is None:
        means = _posterior_means(run, skills, episodes)
    return decoder_metrics(skills, episodes, means, EVAL_BATCH, run.device)


def _posterior_means(run: Run, skills: Any, episodes: Sequence[Episode]) -> list[np.ndarray]:
    examples = _gt_segments(run, episodes)
    return [m for m, _ in posterior_parameters(skills, examples, EVAL_BATCH, run.device)]


def _gt_segments(run: Run, episodes: Sequence[Episode]) -> list[SkillExample]:
    use_goal = run.config.skills.encoder_goal
    return [
        SkillExample(**steps_of(e), ends=ends_of(e), goal=run.text_ids(e.goal) if use_goal else ())
        for e in episodes
    ]


# ---- 4. prior --------------------------------------------------------------------------------


def skill_targets(
    run: Run, skills: Any, episodes: Sequence[Episode]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """q's (mean, std) [J, Z] of each episode's ground-truth segments (q frozen, eval mode).

    q does not read the goal unless ``skills.encoder_goal``, so it runs once per trajectory.
    """
    goal = run.config.skills.encoder_goal
    unique = list(episodes) if goal else one_per_trajectory(episodes)
    computed = posterior_parameters(skills, _gt_segments(run, unique), EVAL_BATCH, run.device)
    by_key = {_target_key(run, e): p for e, p in zip(unique, computed, strict=True)}
    return [by_key[_target_key(run, e)] for e in episodes]


def _target_key(run: Run, episode: Episode) -> str:
    return episode.episode_id if run.config.skills.encoder_goal else episode.trajectory_id


def prior_stage(run: Run) -> None:
    """Adapt the skill prior to the frozen posterior on the ann subset (Algorithm 2)."""
    if finished(run, "prior"):
        return
    started = time.perf_counter()
    cfg = run.config
    skills = _load(run, "skills", build_skills(cfg, run.spaces, run.vocab_size), "the prior stage")
    job = prior_job(run, skills)
    job.fit(run)
    prior = job.model.to(run.device).eval()

    def metrics_of(episodes: list[Episode]) -> dict[str, Any]:
        posteriors = skill_targets(run, skills, episodes)
        flat = [(m[j], s[j]) for m, s in posteriors for j in range(len(m))]
        out: dict[str, Any] = {}
        starts = [o for e in episodes for o in start_observations(e)]
        for name, text_of in (("plan", _plan_text), ("human", _human_text)):
            texts = [run.text_ids(t) for e in episodes for t in _prior_texts(run, e, text_of)]
            means = per_episode(prior_means(prior, texts, EVAL_BATCH, run.device, starts), episodes)
            out[f"kl_{name}"] = prior_kl(prior, texts, flat, EVAL_BATCH, run.device, starts)
            out[f"z_from_prior_{name}"] = _decoder(run, skills, episodes, means)
        out["z_from_q"] = _decoder(run, skills, episodes, [m for m, _ in posteriors])
        return out

    metrics = _per_split(run, metrics_of)
    metrics["train_skills"] = len(job.dataset)
    record_stage(run, "prior", started, metrics)


def prior_job(run: Run, skills: Any) -> StageJob:
    """The prior, the KL of Eq. 6 and (instruction, frozen q of its segment) pairs of ann."""
    cfg = run.config
    annotated = run.split.annotated(run.train)
    if not annotated:
        raise RunError("the ann subset is empty: raise data.ann_percent")
    annotated += renavigated_annotated(run)
    targets = skill_targets(run, skills, annotated)
    reads = cfg.prior.observation
    examples = [
        PriorExample(run.text_ids(text), mean[j], std[j], start if reads else None)
        for episode, (mean, std) in zip(annotated, targets, strict=True)
        for j, (text, start) in enumerate(
            zip(_prior_texts(run, episode, _plan_text), start_observations(episode), strict=True)
        )
    ]
    seed_initialisation(run, "prior")
    prior = build_prior(cfg, run.vocab_size, run.spaces)
    return StageJob("prior", prior, _prior_loss, examples, collate_prior, cfg.prior, units=None)


def _prior_texts(run: Run, episode: Episode, text_of: Callable[[Any], str]) -> list[str]:
    """What the prior reads for each subtask of ``episode`` (``prior.following``: and the next)."""
    return prior_inputs([text_of(s) for s in episode.subtasks], run.config.prior.following)


def _plan_text(subtask: Any) -> str:
    return subtask.plan_text or ""


def _human_text(subtask: Any) -> str:
    return subtask.instruction or subtask.plan_text or ""


def per_episode(flat: Sequence[np.ndarray], episodes: Sequence[Episode]) -> list[np.ndarray]:
    """Per-subtask vectors of all ``episodes`` in order, stacked per episode ([J, Z] each)."""
    grouped, offset = [], 0
    for episode in episodes:
        count = len(episode.subtasks)
        grouped.append(np.stack(flat[offset : offset + count]))
        offset += count
    return grouped


def _prior_loss(model: Any, batch: dict[str, torch.Tensor]) -> Any:
    return model.loss(prior_of_batch(model, batch), batch["mean"], batch["std"])


# ---- 5. describer ----------------------------------------------------------------------------


def describer_examples(
    describer: Describer,
    episodes: Sequence[Episode],
    retry_fraction: float = 0.0,
    seed: int = 0,
) -> list[DescriberExample]:
    """(goal + previous plan texts) -> next plan text, and -> end of plan after the last.

    A grounded describer also reads the expert's grounding before each subtask (observations
    up to its first step, read by its observation reader); ``retry_fraction`` of the subtasks
    add an example in which that subtask has just failed (or timed out) and is the target
    again.
    """
    rng = np.random.default_rng(seed)
    examples = []
    for episode in episodes:
        plans = [s.plan_text or "" for s in episode.subtasks]
        if isinstance(describer, PlanDescriber):  # the whole plan is one target
            target = describer.plan_target_ids(episode.goal, plans)
            examples.append(
                DescriberExample(tuple(describer.input_ids(episode.goal)), tuple(target))
            )
            continue
        read = describer.observation_reader
        groundings = expert_groundings(episode, read) if describer.grounded else None
        for j in range(len(plans) + 1):
            target = plans[j] if j < len(plans) else None
            grounding = groundings[j] if groundings is not None else None
            examples.append(
                DescriberExample(
                    tuple(describer.input_ids(episode.goal, plans[:j], grounding)),
                    tuple(describer.target_ids(target, episode.goal)),
                )
            )
            if grounding is not None and target is not None and rng.random() < retry_fraction:
                verdict = FAILED if rng.random() < 0.5 else TIMEOUT
                retry = replace(grounding, verdicts=(*grounding.verdicts, verdict))
                examples.append(
                    DescriberExample(
                        tuple(describer.input_ids(episode.goal, plans[: j + 1], retry)),
                        tuple(describer.target_ids(target, episode.goal)),
                    )
                )
    return examples


def describer_stage(run: Run) -> None:
    """Train the describer on the ann subset; exact match of its plans on the validation splits."""
    if finished(run, "describer"):
        return
    started = time.perf_counter()
    cfg = run.config
    if cfg.describer.kind == "retrieval":
        describer: InstructionWriter = retrieval_describer(run)
        examples = len(describer.plans())
    else:
        job = describer_job(run)
        if run.ctx.is_main:
            job.model.save_spec(run.folder / DESCRIBER_SPEC)
        job.fit(run)
        describer = job.model.to(run.device).eval()
        examples = len(job.dataset)
    metrics = _per_split(
        run, lambda eps: describer_metrics(describer, eps, 64, cfg.agent.max_subtasks)
    )
    metrics["train_examples"] = examples
    record_stage(run, "describer", started, metrics)


def retrieval_describer(run: Run) -> RetrievalDescriber:
    """The retrieval describer of the ann subset's plans, written as the stage's weights."""
    cfg = run.config
    plans = [(e.goal, [s.plan_text or "" for s in e.subtasks]) for e in _annotated(run)]
    describer = RetrievalDescriber.build(cfg.describer, plans)
    attach_environment(describer, cfg, run.spaces.observation)
    _check_lexicon(describer, cfg)
    if run.ctx.is_main:
        describer.save_spec(run.folder / DESCRIBER_SPEC)
        write_unoptimised_stage(run.folder, "describer", describer)
    distributed.barrier(run.ctx)
    return describer.eval()


def _annotated(run: Run) -> list[Episode]:
    """The ann subset a describer learns from (a RunError where it is empty)."""
    annotated = run.split.annotated(run.train)
    if not annotated:
        raise RunError("the ann subset is empty: raise data.ann_percent")
    return annotated


def _check_lexicon(describer: InstructionWriter, cfg: Config) -> None:
    """RunError where a delexicalised describer's environment names no objects."""
    if cfg.describer.delexicalize and describer.lexicon is None:
        raise RunError(
            f"describer.delexicalize: environment {cfg.data.env!r} has no lexicon of the "
            "objects its goals name (alfred and babyai have one); set describer.delexicalize=false"
        )


def describer_job(run: Run) -> StageJob:
    """The T5 describer, its token cross-entropy and the plans of the ann subset."""
    cfg = run.config
    annotated = _annotated(run)
    seed_initialisation(run, "describer")
    describer = describer_class(cfg.describer.history).build(cfg.describer, run.tokenizer)
    attach_environment(describer, cfg, run.spaces.observation)
    _check_lexicon(describer, cfg)
    examples = describer_examples(describer, annotated, cfg.describer.retry_fraction, cfg.seed)

    def collate(items: list[DescriberExample]) -> dict[str, torch.Tensor]:
        return describer.collate_texts([e.inputs for e in items], [e.target for e in items])

    return StageJob(
        "describer", describer, _describer_loss, examples, collate, cfg.describer, _target_tokens
    )


def _target_tokens(batch: dict[str, torch.Tensor]) -> int:
    return int((batch["labels"] >= 0).sum())


def _describer_loss(model: Describer, batch: dict[str, torch.Tensor]) -> Any:
    logits = model(batch["input_ids"], batch["attention_mask"], batch["labels"])
    return model.loss(logits, batch["labels"])


STAGE_FUNCTIONS: dict[str, Callable[[Run], None]] = {
    "separator": separator_stage,
    "segment": segment_stage,
    "skills": skills_stage,
    "prior": prior_stage,
    "describer": describer_stage,
}
