"""`slhsp sim`: the symbolic ALFRED simulator: replay the expert, benchmark, render, fuzz."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import limit_option, resolve_workers, workers_option

ROOT_HELP = "ALFRED data root (holds json_2.1.0/ and layouts/); default: $SLHSP_ALFRED"


def register(app: typer.Typer) -> None:
    """Add the `sim` command group to ``app``."""
    sim_app = typer.Typer(
        help="Symbolic ALFRED simulator.", no_args_is_help=True, rich_markup_mode="markdown"
    )
    sim_app.command("replay")(replay)
    sim_app.command("ceiling")(ceiling)
    sim_app.command("bench")(bench)
    sim_app.command("render")(render)
    sim_app.command("fuzz")(fuzz)
    app.add_typer(sim_app, name="sim")


def replay(
    split: str = typer.Option("valid_seen", help="train, valid_seen or valid_unseen"),
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
    workers: int = workers_option(),
    limit: int | None = limit_option("trials"),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="skip unreadable trials, list them"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Replay the expert of every trial of a split; report action, goal and subgoal success."""
    from slhsp.envs.alfred.replay import replay_split
    from slhsp.envs.alfred.trial import TrialError

    with user_errors(ValueError, OSError, TrialError):
        report = replay_split(
            split, alfred_root, workers=resolve_workers(workers), limit=limit, skip_bad=skip_bad,
            progress=not as_json,
        )  # fmt: skip
    summary = report.to_dict()
    if as_json:
        summary["failures"] = [{"trial": t, "reason": r} for t, r in report.failures()]
        summary["skipped_trials"] = [{"trial": s.trial, "error": s.error} for s in report.skipped]
        typer.echo(json.dumps(summary))
        return
    for key in ("split", "trials", "skipped", "steps", "action_success",
                "trials_without_failed_action", "goal_success", "subgoal_success_all",
                "instance_agreement", "seconds", "workers"):  # fmt: skip
        typer.echo(f"{key:>30}: {summary[key]}")
    typer.echo(f"{'goal success by task type':>30}:")
    for name, rate in summary["goal_success_by_task_type"].items():
        typer.echo(f"{name:>44}  {rate}")
    typer.echo(f"{'subgoal success by type':>30}:")
    for name, rate in summary["subgoal_success"].items():
        typer.echo(f"{name:>44}  {rate}")
    failures = report.failures()
    typer.echo(f"\n{len(failures)} trial(s) missed the goal:")
    for trial, reason in failures:
        typer.echo(f"  {trial}: {reason}")
    for skipped in report.skipped:
        typer.echo(f"  skipped {skipped.trial}: {skipped.error}")


def ceiling(
    split: str = typer.Option("valid_unseen", help="train, valid_seen or valid_unseen"),
    nav: str = typer.Option(
        "pose", "--nav", help="navigator: expert (its own actions), pose or scene"
    ),
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
    workers: int = workers_option(),
    limit: int | None = limit_option("trials"),
    task: str | None = typer.Option(
        None, "--task", help="only the trials whose task folder contains this text"
    ),
    out: Path | None = typer.Option(None, "--out", help="also write every outcome here (JSONL)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON line"),
) -> None:
    """Goal success with ground-truth plans, the expert's manipulation and a navigator.

    Every task (annotation) of the split runs with its plan texts, the expert's own actions in
    every non-navigation subtask and the navigator for every "Go to the X": the most any
    learned agent can reach with this navigator. Prints goal success, GC, PLW, and where the
    failures stopped (the first failed subgoal per kind and task type).
    """
    from dataclasses import asdict

    from slhsp.evaluation.ceiling import ceiling as run_ceiling
    from slhsp.evaluation.report import write_jsonl

    with user_errors(ValueError, OSError):
        summary, outcomes = run_ceiling(
            split,
            nav,
            alfred_root,
            workers=resolve_workers(workers),
            limit=limit,
            progress=not as_json,
            task=task,
        )
        if out is not None:
            write_jsonl(out, [asdict(o) for o in outcomes])
    if as_json:
        typer.echo(json.dumps(summary))
        return
    for key, value in summary.items():
        typer.echo(f"{key:>28}: {value}")


def bench(
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
    steps: int = typer.Option(200_000, help="random actions to time in one process"),
    seed: int = typer.Option(0, help="random seed"),
    replay_split: str | None = typer.Option(
        "train", "--replay-split", help="split whose full replay is timed ('' to skip)"
    ),
    replay_workers: int = typer.Option(
        0, "--replay-workers", min=0, help="processes for the timed replay (0: one per core)"
    ),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Time random stepping, view computation, lockstep envs and a split's replay; RSS."""
    from slhsp.envs.alfred.bench import bench as run_bench

    with user_errors():
        result = run_bench(
            alfred_root, steps=steps, seed=seed, replay=replay_split or None,
            replay_workers=resolve_workers(replay_workers),
        )  # fmt: skip
    if as_json:
        typer.echo(json.dumps(result))
        return
    for key, value in result.items():
        typer.echo(f"{key:>24}: {value}")


def render(
    split: str = typer.Option(..., help="split of the trial"),
    trial: str = typer.Option(..., help="trial: task/trial, the trial folder or split/task/trial"),
    out: Path = typer.Option(..., help="PNG file to write"),
    annotation: int = typer.Option(0, help="annotation whose instructions label the subtasks"),
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
) -> None:
    """Draw a top-down map of a trial: floor, objects, the expert's path coloured by subtask."""
    from slhsp.envs.alfred.render import render_trial
    from slhsp.envs.alfred.scene import SceneLibrary
    from slhsp.envs.alfred.trial import TrialError

    with user_errors(ValueError, OSError, TrialError):
        library = SceneLibrary(alfred_root)
        loaded = library.trial(library.find(split, trial))
        if not loaded.has_plan:
            raise ValueError(f"{loaded.path}: test trials have no expert path to draw")
        if not 0 <= annotation < max(1, len(loaded.annotations)):
            raise ValueError(
                f"annotation {annotation} out of range 0..{len(loaded.annotations) - 1}"
            )
        path = render_trial(library.scene(loaded.floor_plan), loaded, out, annotation=annotation)
    typer.echo(f"wrote {path}")


def fuzz(
    alfred_root: Path | None = typer.Option(None, "--alfred-root", help=ROOT_HELP),
    steps: int = typer.Option(1_000_000, help="random actions in total"),
    trials_per_floor_plan: int = typer.Option(2, help="trials drawn from each floor plan"),
    seed: int = typer.Option(0, help="random seed"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
) -> None:
    """Random actions on every floor plan, checking the state invariants after every step."""
    from slhsp.envs.alfred.fuzz import fuzz as run_fuzz

    with user_errors():
        report = run_fuzz(
            alfred_root, steps=steps, trials_per_floor_plan=trials_per_floor_plan, seed=seed,
            progress=not as_json,
        )  # fmt: skip
    summary = report.to_dict()
    if as_json:
        typer.echo(json.dumps(summary))
    else:
        for key, value in summary.items():
            typer.echo(f"{key:>20}: {value}")
    if report.violations or report.exceptions:
        raise typer.Exit(code=1)
