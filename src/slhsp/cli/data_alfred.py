"""`slhsp data alfred`: replay a split's ALFRED experts and store one episode per annotation
(observations: the symbolic view, or ALFRED's ResNet-18 frame features with ``--features``)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from slhsp.cli.errors import user_errors
from slhsp.cli.options import (
    layout_option,
    limit_option,
    resolve_workers,
    workers_option,
    writable_output,
)


def register(app: typer.Typer) -> None:
    """Add the `alfred` command to the `data` group ``app``."""
    app.command("alfred")(alfred)


def alfred(
    split: str = typer.Option(..., help="train, valid_seen or valid_unseen (tests have no plan)"),
    out: Path = typer.Option(..., help="episode store to write (.npz)"),
    alfred_root: Path | None = typer.Option(
        None,
        "--alfred-root",
        help="ALFRED data root (json_2.1.0/, layouts/); default $SLHSP_ALFRED",
    ),
    workers: int = workers_option(),
    skip_bad: bool = typer.Option(False, "--skip-bad", help="skip unreadable trials, list them"),
    limit: int | None = limit_option("trials of the split"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON object"),
    layout: str = layout_option(),
    features: Path | None = typer.Option(
        None,
        "--features",
        help="ALFRED's ResNet-18 features root (its json_feat_2.1.0/ or full_2.1.0/ download: "
        "<split>/<task>/<trial>/feat_conv.pt): store those as observations (env alfred-features)",
    ),
    renavigate: bool = typer.Option(
        False,
        "--renavigate",
        help="store the experts with the scene navigator's paths in place of their Go tos "
        "(trials whose replay then fails are left out and counted); train with "
        "data.renavigated=STORE",
    ),
    perturb: bool = typer.Option(
        False,
        "--perturb-arrivals",
        help="store the experts with each arrival before an interaction knocked off its pose "
        "by 1-2 unrecorded actions and the way back recorded (failed replays left out and "
        "counted); train with data.renavigated=STORE",
    ),
) -> None:
    """Build the episodes of an ALFRED split (expert replayed in the symbolic simulator).

    With --features the observations are ALFRED's ResNet-18 maps of the frame before each low
    action (float16 [T, 512, 7, 7], a memory-mapped store; see docs/alfred-features.md)
    instead of the symbolic view; a trial whose frames do not match its actions is an error
    (--skip-bad: skipped and listed). With --renavigate each GotoLocation of the expert is
    replaced by the scene navigator's path to where the next subgoal's objects are in reach
    (the low level then learns to act from the poses the navigator leaves it at). With
    --perturb-arrivals the agent is knocked off the expert's pose after each Go to that an
    interaction follows, and the interaction's subtask starts with the way back (the low level
    then learns to correct an arrival that is near but not on the pose).
    """
    import time

    from slhsp.data.store import save_episodes
    from slhsp.envs.alfred.episodes import build_episodes
    from slhsp.envs.alfred.features import build_feature_store
    from slhsp.envs.alfred.trial import TrialError

    with user_errors(ValueError, OSError, TrialError):
        writable_output(out)
        if features is not None and (renavigate or perturb):
            raise ValueError("--renavigate and --perturb-arrivals have no frames to store: "
                             "leave out --features")  # fmt: skip
        if renavigate and perturb:
            raise ValueError("--renavigate and --perturb-arrivals exclude each other")
        if features is not None:
            build = build_feature_store(
                split, out, features, alfred_root, workers=resolve_workers(workers), limit=limit,
                skip_bad=skip_bad, progress=not as_json,
                layout="stored" if layout == "auto" else layout,
            )  # fmt: skip
            report, summary = build.report, build.summary()
            write_seconds = build.features_seconds
        else:
            report = build_episodes(
                split, alfred_root, workers=resolve_workers(workers), limit=limit,
                skip_bad=skip_bad, progress=not as_json,
                renavigation="scene" if renavigate else "perturbed" if perturb else "",
            )  # fmt: skip
            if not report.episodes:
                raise ValueError(f"no episodes built for split {split} (all trials skipped?)")
            start = time.perf_counter()
            save_episodes(out, report.episodes, layout)
            write_seconds = time.perf_counter() - start
            summary = report.summary()
    summary.update(
        out=str(out), store_mb=round(out.stat().st_size / 2**20, 1),
        write_s=round(write_seconds, 2),
    )  # fmt: skip
    if as_json:
        summary["skipped_trials"] = [{"trial": s.trial, "error": s.error} for s in report.skipped]
        typer.echo(json.dumps(summary))
        return
    for key, value in summary.items():
        typer.echo(f"{key:>24}: {value}")
    for skipped in report.skipped:
        typer.echo(f"  skipped {skipped.trial}: {skipped.error}")
