"""Figure 5: t-SNE of skill-prior and skill-posterior samples, one panel per subtask type.

For an equal number of ground-truth subtasks of each type (chosen at random, seeded), one z is
sampled from the skill prior p_rho(z | plan text of the subtask) and one from the skill
posterior q_phi(z | the subtask's segment of the expert trajectory). All samples are embedded
together by scikit-learn's t-SNE (perplexity 20 as in the paper, fewer when there are too few
points); each panel highlights one type (prior red, posterior blue) over the others in grey.

Types with fewer than ``MIN_PER_KIND`` subtasks are left out (BabyAI's rare merged kinds such
as ``open+open``), so that every panel has the same number of points (on a split too small
for that, every type with two subtasks is kept). As a number beside the
picture, each type's *nearest-posterior agreement* is given: the fraction of its prior samples
whose nearest posterior sample in z space (Euclidean, before t-SNE) belongs to the same type;
with K types of equal size, chance is 1/K.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from slhsp.data.episode import Episode
from slhsp.viz.files import save_figure

MIN_PER_KIND = 10
PRIOR_COLOR, POSTERIOR_COLOR, OTHER_COLOR = "#d62728", "#1f77b4", "#c8c8c8"


def choose_subtasks(
    episodes: Sequence[Episode], per_kind: int, seed: int
) -> tuple[list[str], list[tuple[int, int]]]:
    """The kinds kept and (episode index, subtask index) pairs: the same count per kind."""
    from slhsp.evaluation.report import ordered_kinds

    by_kind: dict[str, list[tuple[int, int]]] = {}
    for e, episode in enumerate(episodes):
        for j, subtask in enumerate(episode.subtasks):
            by_kind.setdefault(subtask.kind, []).append((e, j))
    kinds = [k for k in ordered_kinds(by_kind) if len(by_kind[k]) >= MIN_PER_KIND]
    if not kinds:  # a small split: every type with at least two subtasks
        kinds = [k for k in ordered_kinds(by_kind) if len(by_kind[k]) >= 2]
    if not kinds:
        raise ValueError(f"t-SNE: no subtask type has two subtasks in {len(episodes)} episodes")
    count = min(per_kind, *(len(by_kind[k]) for k in kinds))
    rng = np.random.default_rng(seed)
    chosen = []
    for kind in kinds:
        pool = by_kind[kind]
        chosen += [pool[i] for i in sorted(rng.choice(len(pool), count, replace=False))]
    return kinds, chosen


def skill_samples(
    run_dir: Path, episodes: Sequence[Episode], chosen: Sequence[tuple[int, int]], seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Prior samples [N, Z] (from plan texts) and posterior samples [N, Z] (from segments)."""
    from slhsp.data.text import encode_texts
    from slhsp.training.examples import SkillExample, ends_of, start_observations, steps_of
    from slhsp.training.run import load_models
    from slhsp.training.validation import posterior_parameters, prior_parameters

    models = load_models(run_dir, "cpu", ("skills", "prior"))
    assert models.skills is not None and models.prior is not None
    config = models.config
    limit = config.model.max_text_tokens
    used = sorted({e for e, _ in chosen})
    goal = config.skills.encoder_goal

    def goal_ids(episode: Episode) -> tuple[int, ...]:
        return tuple(encode_texts(models.tokenizer, [episode.goal], limit)[0]) if goal else ()

    examples = [
        SkillExample(**steps_of(episodes[e]), ends=ends_of(episodes[e]), goal=goal_ids(episodes[e]))
        for e in used
    ]
    posteriors = dict(
        zip(used, posterior_parameters(models.skills, examples, 32, "cpu"), strict=True)
    )
    texts = [episodes[e].subtasks[j].plan_text or "" for e, j in chosen]
    ids = [tuple(t) for t in encode_texts(models.tokenizer, texts, limit)]
    starts = [start_observations(episodes[e])[j] for e, j in chosen]
    priors = prior_parameters(models.prior, ids, 64, "cpu", starts)
    z_dim = config.model.z_dim
    rng = np.random.default_rng(seed)
    prior_z = np.stack([m + s * rng.standard_normal(z_dim) for m, s in priors])
    post = [(posteriors[e][0][j], posteriors[e][1][j]) for e, j in chosen]
    posterior_z = np.stack([m + s * rng.standard_normal(z_dim) for m, s in post])
    return prior_z.astype(np.float32), posterior_z.astype(np.float32)


def nearest_agreement(
    prior_z: np.ndarray, posterior_z: np.ndarray, labels: Sequence[str]
) -> dict[str, float]:
    """Per kind: the fraction of prior samples whose nearest posterior sample has that kind."""
    distances = ((prior_z[:, None, :] - posterior_z[None, :, :]) ** 2).sum(-1)
    nearest = distances.argmin(1)
    kinds = np.asarray(labels)
    same = kinds[nearest] == kinds
    return {kind: float(same[kinds == kind].mean()) for kind in dict.fromkeys(labels)}


def embed(points: np.ndarray, perplexity: float, seed: int) -> tuple[np.ndarray, float]:
    """2-D t-SNE of ``points`` and the perplexity used (lowered when there are few points)."""
    from sklearn.manifold import TSNE
    from threadpoolctl import threadpool_limits

    usable = min(perplexity, max(1.0, (len(points) - 1) / 3.0))
    tsne = TSNE(n_components=2, perplexity=usable, init="pca", random_state=seed)
    with threadpool_limits(1):  # OpenMP threads on busy cores make it many times slower
        return tsne.fit_transform(points.astype(np.float64)), usable


def tsne_section(
    run_dir: Path, episodes: Sequence[Episode], per_kind: int, perplexity: float, seed: int
) -> dict[str, Any]:
    """Samples, their 2-D embedding and the agreement figures of one run on some episodes."""
    kinds, chosen = choose_subtasks(episodes, per_kind, seed)
    prior_z, posterior_z = skill_samples(run_dir, episodes, chosen, seed)
    labels = [episodes[e].subtasks[j].kind for e, j in chosen]
    coords, used = embed(np.concatenate([prior_z, posterior_z]), perplexity, seed)
    agreement = nearest_agreement(prior_z, posterior_z, labels)
    count = len(chosen)
    return {
        "kinds": kinds,
        "per_kind": count // len(kinds),
        "perplexity": used,
        "chance": 1.0 / len(kinds),
        "nearest_posterior_agreement": agreement,
        "points": [
            {
                "kind": labels[i % count],
                "source": "prior" if i < count else "posterior",
                "episode_id": episodes[chosen[i % count][0]].episode_id,
                "subtask": chosen[i % count][1],
                "x": round(float(coords[i, 0]), 4),
                "y": round(float(coords[i, 1]), 4),
            }
            for i in range(2 * count)
        ],
    }


def plot_tsne(section: Mapping[str, Any], out: Path, title: str) -> Path:
    """Draw one panel per kind (prior red, posterior blue, other kinds grey) to ``out``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    kinds = list(section["kinds"])
    points = section["points"]
    xy = np.array([[p["x"], p["y"]] for p in points])
    kind_of = np.array([p["kind"] for p in points])
    source = np.array([p["source"] for p in points])
    columns = min(4, len(kinds))
    rows = math.ceil(len(kinds) / columns)
    figure = Figure(figsize=(3.2 * columns, 3.2 * rows + 0.6), dpi=110)
    FigureCanvasAgg(figure)
    axes_grid = figure.subplots(rows, columns, squeeze=False)
    agreement = section.get("nearest_posterior_agreement", {})
    for index, axes in enumerate(axes_grid.flat):
        if index >= len(kinds):
            axes.axis("off")
            continue
        kind = kinds[index]
        mine = kind_of == kind
        axes.scatter(*xy[~mine].T, s=4, color=OTHER_COLOR, linewidths=0)
        for name, color in (("posterior", POSTERIOR_COLOR), ("prior", PRIOR_COLOR)):
            chosen = mine & (source == name)
            axes.scatter(*xy[chosen].T, s=7, color=color, linewidths=0, label=name)
        letter = chr(ord("a") + index)
        share = agreement.get(kind)
        note = f"\nnearest posterior same type: {100 * share:.0f} %" if share is not None else ""
        axes.set_title(f"({letter}) {kind}{note}", fontsize=8)
        axes.set_xticks([])
        axes.set_yticks([])
    axes_grid.flat[0].legend(fontsize=7, loc="best", markerscale=2)
    figure.suptitle(
        f"{title}\nt-SNE (perplexity {section['perplexity']:g}) of skill-prior (red) and "
        f"skill-posterior (blue) samples, {section['per_kind']} per type",
        fontsize=9,
    )
    figure.tight_layout(rect=(0, 0, 1, 0.93))
    return save_figure(figure, out)
