"""``slhsp evaluate``'s library side: evaluate a run folder on a split and write its reports.

:func:`evaluate_run` finds the split's episode store (the run config's ``data.valid[SPLIT]``,
``data.train`` for "train", or an explicit store), checks that the run has the networks each
part needs, then computes the requested parts:

- ``offline``: ``v_exact`` under teacher forcing for each instruction source (plan, human,
  describer), in this process;
- ``tasks``: ``v_task`` and PLW of the full agent, online, over worker processes;
- ``subtasks``: ``v_subtask`` of the low-level policy after each expert prefix, online.

``nav`` (a navigator's name: ``pose`` or ``scene``) runs the online parts as "+nav" (that
navigator executes navigation instructions) and names the files ``<split>-nav-<name>``;
``oracles`` replace learned parts of the agent in the task part
(:mod:`slhsp.evaluation.supervision`) and add ``-oracle-<plan+boundaries+...>``. Results go
to ``RUN/eval/<split>[-nav-N][-oracle-O][-TAG].{json,jsonl,md}``
(:mod:`slhsp.evaluation.report`). Parts already in that file are kept when their fingerprint
(run weights and config, store, limit, agent settings) still matches and dropped otherwise;
requested parts are recomputed unless ``reuse`` is set and their fingerprint matches.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from slhsp.agent.instructions import INSTRUCTION_SOURCES, check_source
from slhsp.config import AgentConfig, Config, read_run_config
from slhsp.data.episode import Episode
from slhsp.data.store import load_episodes
from slhsp.evaluation import report as report_files
from slhsp.evaluation.environments import EnvironmentSpec
from slhsp.evaluation.metrics import (
    end_reasons,
    failure_summary,
    subtask_metrics,
    task_metrics,
    task_metrics_by_type,
)
from slhsp.evaluation.offline import OfflineResult, evaluate_offline
from slhsp.evaluation.parallel import EpisodeSource, OnlineJob, Outcome, RunPolicy, run_online
from slhsp.evaluation.supervision import Oracles
from slhsp.log import Log
from slhsp.methods import Method, find_method
from slhsp.provenance import code_version
from slhsp.training.checkpoint import check_writable
from slhsp.training.examples import check_env, check_observations
from slhsp.training.run import (
    SPACES,
    Spaces,
    environment_spaces,
    stage_finished,
    step_templater,
    with_step_texts,
)


class EvaluationError(ValueError):
    """The run, split or options cannot be evaluated (the message says why)."""


@dataclass(frozen=True)
class EvaluationOptions:
    """What to evaluate and how (see :func:`evaluate_run`)."""

    split: str
    offline: bool = True
    tasks: bool = True
    subtasks: bool = True
    nav: str = ""  # the "+nav" navigator (pose, scene), "" for none
    oracles: tuple[str, ...] = ()  # parts replaced by ground truth in the task part
    workers: int = 1
    limit: int | None = None
    store: Path | None = None
    alfred_root: str | None = None
    batch_size: int = 64
    reuse: bool = False
    sources: tuple[str, ...] = INSTRUCTION_SOURCES
    agent_overrides: dict[str, Any] = field(default_factory=dict)
    tag: str = ""
    progress: bool = True

    @property
    def name(self) -> str:
        """Base name of the result files."""
        return report_files.result_name(self.split, self.nav, self.oracles, self.tag)

    def parts(self) -> list[str]:
        """The requested sections, in report order."""
        wanted = {"offline": self.offline, "tasks": self.tasks, "subtasks": self.subtasks}
        return [part for part in report_files.SECTIONS if wanted[part]]


def split_store(run_dir: Path, config: Config, split: str, store: Path | None = None) -> Path:
    """The episode store of ``split``: ``store`` if given, else the run config's."""
    if store is not None:
        path = Path(store)
        if not path.is_file():
            raise EvaluationError(f"--store {path}: no such episode store")
        return path
    known = {"train": config.data.train, **config.data.valid}
    given = known.get(split)
    if not given:
        names = ", ".join(name for name, value in known.items() if value) or "none"
        raise EvaluationError(
            f"unknown split {split!r} for {run_dir}: its config.yaml names {names} "
            "(data.train, data.valid); pass --store PATH for another store"
        )
    relative = Path(given)
    candidates = [relative] if relative.is_absolute() else [
        Path.cwd() / relative, run_dir / relative, run_dir.parent / relative,
        run_dir.parent.parent / relative,
    ]  # fmt: skip
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise EvaluationError(
        f"split {split!r}: episode store {given} (from {run_dir / 'config.yaml'}) not found "
        f"(looked in {', '.join(str(c.parent) for c in candidates)}); pass --store PATH"
    )


def check_networks(
    run_dir: Path,
    method: Method,
    parts: Sequence[str],
    sources: Sequence[str],
    given_plans: bool = False,
) -> None:
    """Raise EvaluationError naming the first network a requested part needs and lacks
    (``given_plans``: the plan oracle writes the task part's plans, so no describer)."""
    for part in parts:
        needed = list(method.inference_stages.get(part, ()))
        if part == "tasks" and given_plans and "describer" in needed:
            needed.remove("describer")
        if part == "offline" and "describer" in sources and "describer" in method.stages:
            needed.append("describer")
        for stage in needed:
            output = method.output_files.get(stage)
            if not stage_finished(run_dir, stage, output):
                raise EvaluationError(
                    f"{run_dir}: the {part} evaluation needs the trained {stage!r} network, "
                    f"which is not finished there; run `slhsp train --out {run_dir} --stage "
                    f"{stage} ...` first, or choose other parts (--offline/--online/--subtasks)"
                )


def fingerprint(run_dir: Path, store: Path, options: EvaluationOptions, part: str) -> dict:
    """What a section's results depend on: weights, config, store, limit and settings."""
    weights = {
        path.parent.name: [path.stat().st_size, path.stat().st_mtime_ns]
        for path in sorted(run_dir.glob("*/model.safetensors"))
    }
    stat = store.stat()
    record: dict[str, Any] = {
        "config_sha1": hashlib.sha1((run_dir / "config.yaml").read_bytes()).hexdigest(),
        "weights": weights,
        "store": [str(store.resolve()), stat.st_size, stat.st_mtime_ns],
        "limit": options.limit,
    }
    if part == "offline":
        record["sources"] = list(options.sources)
    else:
        record["nav"] = options.nav
        if options.oracles:
            record["oracles"] = list(Oracles.parse(options.oracles).names)
        record["agent_overrides"] = dict(sorted(options.agent_overrides.items()))
    return record


def evaluate_run(
    run_dir: str | Path,
    options: EvaluationOptions,
    command: str = "",
    log: Log | None = None,
) -> dict[str, Any]:
    """Evaluate a run folder on a split, write ``RUN/eval/<name>.*`` and return the report."""
    say = log or (lambda line: None)
    run_dir = Path(run_dir)
    if not (run_dir / "config.yaml").is_file():
        raise EvaluationError(f"{run_dir}: not a run folder (no config.yaml)")
    config = read_run_config(run_dir / "config.yaml")
    method = find_method(config.method)
    for source in options.sources:
        check_source(source, method.sources)
    parts = options.parts()
    if not parts:
        raise EvaluationError("nothing to evaluate: choose --offline, --online and/or --subtasks")
    if options.workers < 1 or options.batch_size < 1:
        raise EvaluationError("--workers and --batch-size must be at least 1")
    try:
        oracles = Oracles.parse(options.oracles)
    except ValueError as error:
        raise EvaluationError(f"--oracle: {error}") from None
    if oracles.names and "subtasks" in parts:
        raise EvaluationError("--oracle applies to whole tasks: evaluate with --online only")
    store = split_store(run_dir, config, options.split, options.store)
    check_networks(run_dir, method, parts, options.sources, given_plans=oracles.plan)
    agent = _agent_config(config, options.agent_overrides)
    if options.nav and not EnvironmentSpec(config.data.env).has_navigator:
        raise EvaluationError(f"--nav: the {config.data.env} environment has no navigator")
    try:
        environment = EnvironmentSpec(config.data.env, options.alfred_root, options.nav)
    except ValueError as error:
        raise EvaluationError(f"--nav: {error}") from None
    if "tasks" in parts or "subtasks" in parts:
        environment.check()
    out = run_dir / "eval"
    name = _result_name(run_dir, config, store, options)
    check_results_writable(out)
    json_path, jsonl_path = out / f"{name}.json", out / f"{name}.jsonl"
    previous = _read_previous(json_path)
    rows = report_files.read_jsonl(jsonl_path)
    episodes = with_step_texts(load_episodes(store)[: options.limit], config.data)
    if not episodes:
        raise EvaluationError(f"{store}: no episodes to evaluate")
    _check_store(run_dir, config, store, episodes)
    report: dict[str, Any] = {
        "run": str(run_dir),
        "method": config.method,
        "split": options.split,
        "store": str(store),
        "env": config.data.env,
        "nav": options.nav,
        "oracles": list(oracles.names),
        "episodes": len(episodes),
        "limit": options.limit,
        "seed": config.seed,
        "agent": agent.model_dump(),
        "command": command,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "outcomes": jsonl_path.name,
    }
    kept_rows: list[dict[str, Any]] = []
    for part in report_files.SECTIONS:
        current = fingerprint(run_dir, store, options, part)
        old = previous.get(part)
        fresh = old is not None and old.get("fingerprint") == current
        if part not in parts or (options.reuse and fresh):
            if fresh:
                report[part] = old
                kept_rows += [r for r in rows if r.get("section") == part]
                say(f"{part}: kept from {json_path}" if part not in parts else f"{part}: reused")
            elif old is not None:
                say(f"{part}: dropped from {json_path} (computed from other weights or data)")
            continue
        if old is not None:
            say(f"{part}: recomputing (pass --reuse to keep matching results)")
        section, new_rows = _compute(
            part, run_dir, config, store, episodes, options, agent, environment, say
        )
        section["fingerprint"] = current
        section["code"] = code_version()  # which code computed it (a reused one keeps its own)
        report[part] = section
        kept_rows += new_rows
    report_files.write_jsonl(jsonl_path, kept_rows)
    report_files.write_json(json_path, report)
    report_files.write_text(out / f"{name}.md", report_files.markdown(report))
    return report


def _check_store(run_dir: Path, config: Config, store: Path, episodes: list[Episode]) -> None:
    """EvaluationError when the store's episodes are not of the run's environment and spaces."""
    try:
        check_env(episodes, config.data.env, str(store))
    except ValueError as error:
        raise EvaluationError(f"{error}, the run being {run_dir}") from None
    recorded = run_dir / SPACES  # the run's own record, else what its environment declares
    spaces = (
        Spaces.from_json(json.loads(recorded.read_text()))
        if recorded.is_file()
        else environment_spaces(config.data.env)
    )
    try:
        check_observations(episodes, spaces.observation, str(store))
    except ValueError as error:
        raise EvaluationError(f"{error} ({run_dir} was trained on those)") from None


def _result_name(run_dir: Path, config: Config, store: Path, options: EvaluationOptions) -> str:
    """The files' base name; results on a store other than the split's own are kept apart
    (``-store-<stem>``), so they never replace the split's results."""
    if options.store is None:
        return options.name
    try:
        own = split_store(run_dir, config, options.split)
    except EvaluationError:
        own = None
    if own is not None and own.resolve() == store.resolve():
        return options.name
    tag = "-".join(part for part in (f"store-{store.stem}", options.tag) if part)
    return report_files.result_name(options.split, options.nav, options.oracles, tag)


def check_results_writable(folder: Path) -> None:
    """EvaluationError unless files can be written into ``folder`` (checked before any work)."""
    try:
        check_writable(folder)
    except OSError as error:
        raise EvaluationError(
            f"{folder}: cannot write the results there ({error}); make it writable or "
            "evaluate a copy of the run folder"
        ) from None


def _agent_config(config: Config, overrides: dict[str, Any]) -> AgentConfig:
    try:
        return AgentConfig.model_validate({**config.agent.model_dump(), **overrides})
    except ValueError as error:
        raise EvaluationError(f"agent overrides {overrides}: {error}") from error


def _read_previous(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        value = json.loads(path.read_text())
    except json.JSONDecodeError:
        return {}
    return value if isinstance(value, dict) else {}


def _compute(
    part: str,
    run_dir: Path,
    config: Config,
    store: Path,
    episodes: list[Episode],
    options: EvaluationOptions,
    agent: AgentConfig,
    environment: EnvironmentSpec,
    say: Log,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    if part == "offline":
        return _offline(run_dir, config, episodes, options, say)
    started = time.perf_counter()
    job = OnlineJob(
        part,  # type: ignore[arg-type]
        navigate=bool(options.nav),
        batch_size=options.batch_size,
        max_subtask_steps=agent.max_subtask_steps,
        seed=config.seed,
        oracles=options.oracles if part == "tasks" else (),
    )
    given_plans = part == "tasks" and Oracles.parse(job.oracles).plan
    make_policy = RunPolicy(
        str(run_dir), with_planner=part == "tasks" and not given_plans, agent=agent,
        given_plans=given_plans,
    )  # fmt: skip
    source = EpisodeSource(
        store=store.resolve(), limit=options.limit, step_templates=step_templater(config.data)
    )
    outcomes = run_online(
        make_policy, environment.make, source, job, options.workers, options.progress
    )
    seconds = time.perf_counter() - started
    section: dict[str, Any] = {
        "seconds": round(seconds, 2),
        "workers": options.workers,
        "batch_size": options.batch_size,
        "count": len(outcomes),
        "end_reasons": end_reasons(outcomes),
    }
    if part == "tasks":
        section["metrics"] = task_metrics(outcomes)  # type: ignore[arg-type]
        section["by_type"] = task_metrics_by_type(outcomes)  # type: ignore[arg-type]
        section["failures"] = failure_summary(outcomes)  # type: ignore[arg-type]
        steps = sum(o.steps for o in outcomes)
        forced = sum(o.navigator_steps for o in outcomes)
        section["navigator_share"] = 100.0 * forced / steps if steps else 0.0
        metrics = section["metrics"]
        summary = (
            f"v_task {metrics.get('v_task', 0):.2f} %, GC {metrics.get('gc', 0):.2f} %, "
            f"PLW {metrics.get('v_task_plw', 0):.2f} %"
        )
    else:
        section["metrics"] = subtask_metrics(outcomes)  # type: ignore[arg-type]
        summary = f"v_subtask {section['metrics'].get('v_subtask', 0):.2f} %"
    label = part + (f" +nav {options.nav}" if options.nav else "")
    if job.oracles:
        label += f" oracle {Oracles.parse(job.oracles).label}"
    say(f"{label}: {summary} ({len(outcomes)} in {seconds:.1f} s)")
    return section, [_outcome_row(part, o) for o in outcomes]


def _outcome_row(part: str, outcome: Outcome) -> dict[str, Any]:
    row = {"section": part, **asdict(outcome)}
    for key in ("instructions", "records", "goal_conditions"):
        if key in row:
            row[key] = list(row[key])
    return row


def _offline(
    run_dir: Path, config: Config, episodes: list[Episode], options: EvaluationOptions, say: Log
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    started = time.perf_counter()
    predict = find_method(config.method).offline_predictor(run_dir, options.sources)
    results = evaluate_offline(predict, episodes, options.sources, say, options.progress)
    section = {
        "sources": {r.source: r.metrics for r in results},
        "seconds_by_source": {r.source: round(r.seconds, 2) for r in results},
        "seconds": round(time.perf_counter() - started, 2),
    }
    return section, [row for r in results for row in _offline_rows(r, episodes)]


def _offline_rows(result: OfflineResult, episodes: list[Episode]) -> list[dict[str, Any]]:
    return [
        {
            "section": "offline",
            "source": result.source,
            "episode_id": episode.episode_id,
            "matches": [[m.kind, m.matches, m.total] for m in matches],
        }
        for episode, matches in zip(episodes, result.matches, strict=True)
    ]
