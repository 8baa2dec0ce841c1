"""Teacher-forced predictions of the baselines' policy on expert episodes (offline ``v_exact``).

The policy reads each episode's whole expert history in one batched pass and predicts the
greedy action at every step and, where that action is an interaction, the greedy object class
(``NO_ARGUMENT`` otherwise). The flat policy (seq2seq) conditions every step on the goal; the
instruction-conditioned one conditions each ground-truth subtask on a text: its plan text, its
human instruction, or the describer's prediction from the goal and the true plan texts before
it (``agent/instructions.subtask_texts``; None where the describer ended the plan: the
agent would not act there, so those steps are predicted as action -1 and never match).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from slhsp.agent.instructions import mask_unplanned
from slhsp.agent.policy import Predictions
from slhsp.baselines.examples import PolicyExample, TextIds, collate_policy
from slhsp.baselines.network import TextConditionedPolicy
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.matching import action_matches, exact_match_metrics
from slhsp.envs.base import ActionSpace
from slhsp.training.examples import ends_of, map_batches, steps_of


def conditioned_examples(
    episodes: Sequence[Episode],
    text_ids: TextIds,
    texts: Sequence[Sequence[str | None]] | None,
    stop: int | None = None,
) -> list[PolicyExample]:
    """Examples of whole episodes: one goal segment (``texts`` None) or the true subtasks."""
    if texts is None:
        return [
            PolicyExample(
                **steps_of(e), ends=(len(e) - 1,), texts=((text_ids(e.goal),),), stop=stop
            )
            for e in episodes
        ]
    return [
        PolicyExample(
            **steps_of(e), ends=ends_of(e), texts=(tuple(text_ids(t or "") for t in row),)
        )
        for e, row in zip(episodes, texts, strict=True)
    ]


def predict_steps(
    policy: TextConditionedPolicy,
    examples: Sequence[PolicyExample],
    space: ActionSpace,
    device: torch.device | str,
    batch_size: int = 32,
) -> Predictions:
    """Greedy (action, argument) at every step of each example (an appended Stop step too)."""
    policy.eval()
    takes = torch.from_numpy(space.interaction_mask()).to(device)

    def run(batch: dict[str, torch.Tensor]) -> Predictions:
        action_logits, argument_logits = policy.decode(batch)
        actions = action_logits.argmax(-1)
        arguments = torch.full_like(actions, NO_ARGUMENT)
        if argument_logits is not None:
            arguments = torch.where(takes[actions], argument_logits.argmax(-1), arguments)
        lengths = batch["step_valid"].sum(1).tolist()
        actions_np, arguments_np = actions.cpu().numpy(), arguments.cpu().numpy()
        return [
            (actions_np[i, :n].copy(), arguments_np[i, :n].copy()) for i, n in enumerate(lengths)
        ]

    return map_batches(
        examples,
        lambda items: collate_policy(items, draw=False),
        run,
        batch_size,
        device,
        [len(e) for e in examples],
    )


def teacher_forced_predictions(
    policy: TextConditionedPolicy,
    episodes: Sequence[Episode],
    text_ids: TextIds,
    texts: Sequence[Sequence[str | None]] | None,
    space: ActionSpace,
    device: torch.device | str,
    batch_size: int = 32,
) -> Predictions:
    """Per episode: predicted actions [T] and arguments [T] given the expert history."""
    examples = conditioned_examples(episodes, text_ids, texts)
    predictions = predict_steps(policy, examples, space, device, batch_size)
    return predictions if texts is None else mask_unplanned(predictions, episodes, texts)


def exact_metrics(episodes: Sequence[Episode], predictions: Predictions) -> dict[str, float]:
    """``v_exact`` in % overall and per subtask kind (an interaction needs its object class)."""
    return exact_match_metrics(m for row in action_matches(episodes, predictions) for m in row)


def stop_accuracy(
    policy: TextConditionedPolicy,
    episodes: Sequence[Episode],
    text_ids: TextIds,
    stop: int,
    space: ActionSpace,
    device: torch.device | str,
    batch_size: int = 32,
) -> dict[str, float]:
    """How often the flat policy says Stop right after the last expert step, and never before."""
    examples = conditioned_examples(episodes, text_ids, None, stop)
    predictions = predict_steps(policy, examples, space, device, batch_size)
    at_end = [bool(actions[-1] == stop) for actions, _ in predictions]
    early = [bool((actions[:-1] == stop).any()) for actions, _ in predictions]
    return {
        "stop_at_end": 100.0 * float(np.mean(at_end)) if at_end else float("nan"),
        "stop_before_end": 100.0 * float(np.mean(early)) if early else float("nan"),
    }
