"""`slhsp evaluate`: offline and online evaluation of a trained run on one split."""

from __future__ import annotations

import shlex
from pathlib import Path

import typer

from slhsp.cli.errors import fail, user_errors
from slhsp.cli.options import batch_size_option, limit_option, resolve_workers, workers_option
from slhsp.log import info as log_info

ROOT_HELP = "ALFRED data root (holds json_2.1.0/ and layouts/); default: $SLHSP_ALFRED"


def register(app: typer.Typer) -> None:
    """Add the `evaluate` command to ``app``."""
    app.command("evaluate")(evaluate)


def evaluate(
    overrides: list[str] = typer.Argument(
        None, help="agent settings for the online parts, e.g. agent.boundary_threshold=0.7"
    ),
    run: Path = typer.Option(..., "--run", help="run folder (written by `slhsp train`)"),
    split: str = typer.Option(
        ..., "--split", help="split name: train or a key of the run config's data.valid"
    ),
    offline: bool = typer.Option(False, "--offline", help="teacher-forced v_exact"),
    online: bool = typer.Option(False, "--online", help="online tasks: v_task and PLW"),
    subtasks: bool = typer.Option(False, "--subtasks", help="online subtasks: v_subtask"),
    nav: str | None = typer.Option(
        None,
        "--nav",
        help="+nav with this navigator (online parts): pose (to the expert plan's target pose "
        "of the named GotoLocation, the paper's rule-based navigator with ground truth) or "
        "scene (reads only the scene and the planned instructions)",
    ),
    oracle: list[str] = typer.Option(
        [],
        "--oracle",
        help="replace a learned part of the agent in whole tasks (repeatable): plan "
        "(ground-truth plan texts), boundaries (a subtask ends when its ALFRED check holds), "
        "manipulation (the expert's actions inside non-navigation subtasks)",
    ),
    workers: int = workers_option("worker processes for the online parts"),
    batch_size: int = batch_size_option(),
    limit: int | None = limit_option(),
    store: Path | None = typer.Option(
        None, "--store", help="episode store to evaluate (instead of the run config's)"
    ),
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
    reuse: bool = typer.Option(
        False, "--reuse", help="keep existing results computed from the same weights and data"
    ),
    source: list[str] = typer.Option(
        ["plan", "human", "describer"],
        "--instructions",
        help="offline instruction source(s): plan, human, describer (repeatable); for SLHSP "
        "runs also the skill diagnostics posterior (z from q of the true segment) and zero",
    ),
    tag: str = typer.Option("", "--tag", help="suffix of the result files (e.g. an override)"),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="progress bars"),
) -> None:
    """Evaluate a run: offline v_exact, online tasks (v_task, PLW) and subtasks (v_subtask).

    With none of --offline, --online, --subtasks all three run (with --nav: the two online
    ones, which the navigator changes; with --oracle: the tasks). Writes
    RUN/eval/<split>[-nav-NAV][-oracle-O][-TAG].json (every metric, counts, timing, the
    command and seeds), .jsonl (one line per outcome, with one record per instruction of each
    task) and .md (the table printed here). Existing results are recomputed unless --reuse
    finds them computed from the same weights, data and settings.
    """
    from slhsp.config import ConfigError
    from slhsp.data.store import EpisodeStoreError
    from slhsp.evaluation.report import markdown
    from slhsp.evaluation.runner import EvaluationError, EvaluationOptions, evaluate_run
    from slhsp.training.run import RunError

    chosen = offline or online or subtasks
    agent_overrides = {}
    for item in overrides or []:
        key, sep, value = item.partition("=")
        if not sep or not key.startswith("agent."):
            fail(f"override {item!r}: expected agent.KEY=VALUE (e.g. agent.max_subtask_steps=40)")
        import yaml

        agent_overrides[key.removeprefix("agent.")] = yaml.safe_load(value)
    workers = resolve_workers(workers)
    options = EvaluationOptions(
        split=split,
        offline=offline if chosen else not (nav or oracle),
        tasks=online if chosen else True,
        subtasks=subtasks if chosen else not oracle,
        nav=nav or "",
        oracles=tuple(oracle),
        workers=workers,
        limit=limit,
        store=store,
        alfred_root=str(alfred_root) if alfred_root is not None else None,
        batch_size=batch_size,
        reuse=reuse,
        sources=tuple(source),
        agent_overrides=agent_overrides,
        tag=tag,
        progress=progress,
    )
    words = ["slhsp", "evaluate", "--run", str(run), "--split", split]
    words += [f"--{name}" for name, on in (("offline", offline), ("online", online),
              ("subtasks", subtasks), ("reuse", reuse)) if on]  # fmt: skip
    words += ["--nav", nav] if nav else []
    words += [word for name in oracle for word in ("--oracle", name)]
    words += ["--workers", str(workers), "--batch-size", str(batch_size)]
    for flag, value in (("--limit", limit), ("--store", store), ("--alfred-root", alfred_root),
                        ("--tag", tag or None)):  # fmt: skip
        if value is not None:
            words += [flag, str(value)]
    if list(source) != ["plan", "human", "describer"]:
        words += [word for s in source for word in ("--instructions", s)]
    command = shlex.join(words + list(overrides or []))
    errors = (EvaluationError, ConfigError, RunError, EpisodeStoreError, FileNotFoundError)
    with user_errors(*errors, ValueError, OSError):
        report = evaluate_run(run, options, command, log=log_info)
    typer.echo(markdown(report))
