"""`slhsp train`: run the SLHSP training stages into a run folder."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import typer

from slhsp.cli.errors import fail, user_errors
from slhsp.cli.options import writable_output
from slhsp.log import info as log_info


def register(app: typer.Typer) -> None:
    """Add the `train` command to ``app``."""
    app.command("train")(train)


def train(
    overrides: list[str] = typer.Argument(
        None, help="dotted key=value overrides, e.g. data.ann_percent=5 skills.beta=0.02"
    ),
    config: str = typer.Option(
        ..., "--config", help="preset name (paper, cpu, babyai, tiny) or a YAML file"
    ),
    out: Path = typer.Option(..., "--out", help="run folder (created; an existing one resumes)"),
    stage: list[str] = typer.Option(
        ["all"],
        "--stage",
        help="stage(s) of the method (SLHSP: separator, segment, skills, prior, describer) or "
        "all (repeatable)",
    ),
    reuse_from: Path | None = typer.Option(
        None,
        "--reuse-from",
        help="a finished run whose stages with the same settings are copied instead of "
        "trained (an ablation trains only what it changes)",
    ),
) -> None:
    """Train SLHSP: separator -> segment D -> skills (Alg. 1) -> prior (Alg. 2) -> describer.

    With method=seq2seq (seq2seq2seq, pseudo_label) in the config or overrides, the baseline's
    own stages are trained instead (--stage then names those).

    Each stage can run alone and reuses the earlier ones from the run folder; finished stages
    are skipped and an interrupted stage resumes from its last checkpoint. The resolved config,
    split, tokenizer, weights, logs and metrics.json are written into OUT. Under torchrun every
    rank runs this command (`torchrun --nproc_per_node=2 $(which slhsp) train ...`).

    --reuse-from RUN copies each finished stage of RUN whose results the new settings would
    not change (same seed, data and the config sections the stage depends on: SLHSP's
    describer reads only its own section, the prior those of the model, separator, skills and
    prior); the others are trained.
    """
    from slhsp.config import ConfigError, load_config
    from slhsp.data.store import EpisodeStoreError
    from slhsp.methods import train_method
    from slhsp.training.checkpoint import CheckpointError
    from slhsp.training.distributed import launched_world_size
    from slhsp.training.lock import RunBusy, run_lock
    from slhsp.training.run import RunError

    errors = (ConfigError, RunError, EpisodeStoreError, CheckpointError, FileNotFoundError)
    with user_errors(*errors, ValueError, OSError):
        resolved = load_config(config, overrides or [])
        writable_output(out / "config.yaml")
        wanted = None if "all" in stage else stage
        # torchrun's ranks share the folder; one `slhsp train` (or sweep) at a time otherwise
        lock = run_lock(out) if launched_world_size() == 1 else contextlib.nullcontext()
        try:
            with lock:
                if reuse_from is not None:
                    from slhsp.methods import find_method
                    from slhsp.training.reuse import reuse_stages

                    reuse_stages(reuse_from, out, resolved, find_method(resolved.method), log_info)
                metrics = train_method(resolved, out, wanted, log=log_info)
        except RunBusy as busy:
            fail(
                f"{out} is in use by {busy.holder} (another `slhsp train` or sweep); wait for "
                "it to finish or stop it, then run this command again"
            )
        except KeyboardInterrupt:
            fail(
                f"interrupted: the finished stages are kept in {out}, and the stage that was "
                "training resumes from its last checkpoint when this command is run again",
                code=130,
            )
    typer.echo(json.dumps(metrics, indent=2))
