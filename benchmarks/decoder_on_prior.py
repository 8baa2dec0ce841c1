"""An experiment beyond the paper: the skill decoder fine-tuned on D_ann with z = the prior's
mean of each instruction, offline v_exact per subtask kind before and after.

Algorithm 2 trains the prior p(z | g) against the frozen q; the decoder never sees the prior's
z, although online it acts from nothing else. Here the decoder (and the observation and action
embeddings, not q's encoder) of a trained run is fine-tuned for ``--steps`` AdamW steps of
``--batch-size`` trajectories of D_ann (the first annotation of each), segment j decoded with
z = the prior's mean of its instruction's plan text, the same action and object cross-entropy as
Eq. 5's reconstruction term. Offline v_exact with z from the prior (the prior stage's
``z_from_prior_plan``) is printed per subtask kind on each ``--split`` before and after. With
``--out`` the run folder is copied there with the fine-tuned skill weights, so ``slhsp evaluate
--run OUT ...`` measures the agent online with them.

    .venv/bin/python benchmarks/decoder_on_prior.py --run runs/cpu-s0 \\
        --train data/alfred/train.npz --split data/alfred/valid_unseen.npz --steps 600 \\
        --out runs/cpu-s0-decoder-on-prior
"""

from __future__ import annotations

import argparse
import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from slhsp.data.batching import pad_sequences
from slhsp.data.episode import Episode
from slhsp.data.store import load_episodes
from slhsp.data.text import encode_texts
from slhsp.models.skills import action_nll
from slhsp.training.checkpoint import file_sha256, read_json, save_weights, write_json
from slhsp.training.examples import SkillExample, collate_skills, ends_of, steps_of
from slhsp.training.run import RunModels, load_models
from slhsp.training.stages import one_per_trajectory, per_episode
from slhsp.training.validation import decoder_metrics, prior_means

EVAL_BATCH = 64


def prior_skill_means(models: RunModels, episodes: Sequence[Episode]) -> list[np.ndarray]:
    """The prior's mean [J, Z] of each episode's instructions (their plan texts)."""
    assert models.prior is not None
    limit = models.config.model.max_text_tokens
    texts = [s.plan_text or "" for e in episodes for s in e.subtasks]
    ids = [tuple(row) for row in encode_texts(models.tokenizer, texts, limit)]
    return per_episode(prior_means(models.prior, ids, 256, "cpu"), episodes)


def exact_by_kind(models: RunModels, episodes: Sequence[Episode]) -> dict[str, float]:
    """Offline v_exact (%) with z from the prior, overall and per subtask kind."""
    assert models.skills is not None
    means = prior_skill_means(models, episodes)
    metrics = decoder_metrics(models.skills, episodes, means, EVAL_BATCH, "cpu")
    return {k.split("/")[-1]: round(100 * v, 2) for k, v in metrics.items() if "exact" in k}


def fine_tune(
    models: RunModels, annotated: Sequence[Episode], steps: int, batch_size: int, lr: float,
    seed: int,
) -> list[float]:  # fmt: skip
    """Fine-tune the decoder on ``annotated`` with the prior's z; the loss per step (mean NLL)."""
    skills = models.skills
    assert skills is not None
    examples = [SkillExample(**steps_of(e), ends=ends_of(e)) for e in annotated]
    means = prior_skill_means(models, annotated)
    params = [p for name, p in skills.named_parameters() if not name.startswith("encoder.")]
    optimizer = torch.optim.AdamW(params, lr=lr, weight_decay=0.01)
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    skills.train()
    losses = []
    for _ in range(steps):
        chosen = rng.choice(len(examples), min(batch_size, len(examples)), replace=False)
        batch = collate_skills([examples[i] for i in chosen])
        z = pad_sequences([torch.from_numpy(means[i]) for i in chosen], 0.0)
        actions, arguments, valid = batch["actions"], batch["arguments"], batch["step_valid"]
        observations, segments = batch["observations"], batch["segments"]
        logits = skills.decode(observations, actions, arguments, valid, z, segments)
        loss = action_nll(*logits, actions, arguments, valid) / valid.sum()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        optimizer.step()
        losses.append(float(loss.detach()))
    skills.eval()
    return losses


def write_run(models: RunModels, run: Path, out: Path) -> None:
    """A copy of the run folder ``run`` at ``out`` with the fine-tuned skill weights."""
    if out.exists():
        raise SystemExit(f"{out} exists: choose a new --out")
    shutil.copytree(run, out, ignore=shutil.ignore_patterns("eval"))
    weights = out / "skills" / "model.safetensors"
    save_weights(models.skills, weights)
    done = read_json(out / "skills" / "done.json")
    done["sha256"] = file_sha256(weights)
    write_json(out / "skills" / "done.json", done)


def main() -> None:
    """Fine-tune, print (or write as JSON) v_exact per kind before and after."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a trained SLHSP run folder")
    parser.add_argument("--train", type=Path, required=True, help="the run's train store")
    parser.add_argument("--split", type=Path, action="append", required=True, help="valid store")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: default)")
    parser.add_argument("--out", type=Path, help="write the fine-tuned run folder here")
    parser.add_argument("--json", action="store_true", help="print one JSON line")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    models = load_models(args.run, stages=("skills", "prior"))
    annotated_ids = set(read_json(args.run / "split.json")["ann"])
    annotated = one_per_trajectory(
        [e for e in load_episodes(args.train) if e.trajectory_id in annotated_ids]
    )
    splits = {path.stem: load_episodes(path) for path in args.split}
    before = {name: exact_by_kind(models, eps) for name, eps in splits.items()}
    losses = fine_tune(models, annotated, args.steps, args.batch_size, args.lr, args.seed)
    after = {name: exact_by_kind(models, eps) for name, eps in splits.items()}
    if args.out:
        write_run(models, args.run, args.out)
    row = {
        "run": str(args.run), "trajectories": len(annotated), "steps": args.steps,
        "lr": args.lr, "seed": args.seed, "first_loss": losses[0] if losses else None,
        "last_loss": losses[-1] if losses else None, "before": before, "after": after,
    }  # fmt: skip
    if args.json:
        print(json.dumps(row))
        return
    for name in splits:
        for kind in before[name]:
            print(f"{name} {kind}: v_exact {before[name][kind]} -> {after[name][kind]}")


if __name__ == "__main__":
    main()
