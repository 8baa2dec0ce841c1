"""The hierarchical SLHSP agent: describer -> skill prior -> skill decoder, separator ends subtasks.

For each episode the describer writes the next instruction from the goal and the instructions
so far; the skill prior turns it into a skill z (its mean, or a sample with
``agent.sample_skill``); the skill decoder acts greedily from z and the whole history (object
class for interactions); after each action the separator gives the probability that the
subtask just ended, and above the threshold (``agent.boundary_threshold``, by default the one
the separator stage chose on held-out data; or after ``max_subtask_steps``)
the describer is asked for the next instruction. An episode ends at the describer's
end-of-plan, after ``max_subtasks`` instructions, or when the caller stops it (the
environment is done or over its limits).

Many episodes run in lockstep: every call is batched over the running episodes, and the
decoder and separator keep the keys and values of past steps (``models/blocks.KVCache``), so
one step costs one query per episode however long the history is (attention over the cache
grows linearly). Greedy plans do not depend on observations, so each episode's whole plan is
written in a few batched describer calls at ``start``; a forced instruction makes the describer
continue from it instead.

Modes: the full agent (``start(goals)``); the low-level policy alone (``start(goals,
instructions=[...])``: prior + decoder follow the given instruction, the separator decides when
it is done), used for subtask evaluation after an expert prefix (``Prefix``); and externally
driven steps (``act(..., forced_actions=...)``, ``end_subtask``, ``force_instruction``) for
mixing in a navigator (+nav).

Example (the same lockstep loop as ``slhsp evaluate``)::

    from slhsp.agent import HierarchicalAgent
    from slhsp.data.store import load_episodes
    from slhsp.envs.babyai import BabyAIEnv
    from slhsp.evaluation.online import run_tasks

    agent = HierarchicalAgent.load("runs/babyai")
    episodes = load_episodes("data/babyai/valid.npz")[:16]
    outcomes = run_tasks(agent, [BabyAIEnv() for _ in episodes], episodes)
    print(sum(o.success for o in outcomes) / len(outcomes))
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from slhsp.config import AgentConfig
from slhsp.data.batching import pad_sequences, padding_mask
from slhsp.data.episode import NO_ARGUMENT, Episode
from slhsp.data.text import encode_texts
from slhsp.models.blocks import KVCache
from slhsp.models.observation import previous_actions
from slhsp.training.examples import collate_text, segment_ids
from slhsp.training.run import RunModels, load_models

RUNNING = ""
END_OF_PLAN = "end_of_plan"
MAX_SUBTASKS = "max_subtasks"
SUBTASK_DONE = "subtask_done"
MAX_SUBTASK_STEPS = "max_subtask_steps"
STOPPED = "stopped"


@dataclass(frozen=True)
class Prefix:
    """Expert steps taken before the agent takes over (subtask evaluation).

    ``ends`` are the inclusive last steps of the subtasks inside the prefix (the whole prefix
    is one segment when empty); the decoder reads each with the skill encoder's posterior mean
    as its z, as in training. ``instructions`` are those subtasks' plan texts: the describer's
    context in the full agent.
    """

    observations: np.ndarray
    actions: np.ndarray
    arguments: np.ndarray
    ends: tuple[int, ...] = ()
    instructions: tuple[str, ...] = ()

    @classmethod
    def of_episode(cls, episode: Episode, until_step: int) -> Prefix:
        """The first ``until_step`` steps of an expert episode, with its subtasks before that."""
        done = [s for s in episode.subtasks if s.end < until_step]
        ends = tuple(s.end for s in done)
        if until_step and (not ends or ends[-1] != until_step - 1):
            ends = (*ends, until_step - 1)
        return cls(
            episode.observations[:until_step],
            episode.actions[:until_step],
            episode.action_args[:until_step],
            ends,
            tuple(s.plan_text or "" for s in done),
        )

    def __len__(self) -> int:
        return int(self.actions.shape[0])


@dataclass
class AgentState:
    """Where each of B lockstep episodes stands (index i = the i-th goal given to ``start``)."""

    goals: list[str]
    low_level: bool
    done: np.ndarray  # [B] bool
    reasons: list[str]  # why each episode ended ("" while running)
    instructions: list[str | None]  # current instruction
    plans: list[list[str]]  # instructions so far (prefix ones included), current last
    steps: np.ndarray  # [B] steps in the history (prefix included)
    subtask_steps: np.ndarray  # [B] steps taken under the current instruction
    end_probability: np.ndarray  # [B] separator output after the last action
    subtask_ended: np.ndarray  # [B] bool: the last action ended a subtask
    subtask_causes: list[str] = field(default_factory=list)
    """Why the policy last ended each episode's subtask (``subtask_done`` for the separator or
    the caller, ``max_subtask_steps``); read and cleared by the evaluation's records."""
    # ---- internals: one row per running episode ----
    rows: list[int] = field(default_factory=list)
    needs_instruction: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    planned: list[list[str | None]] = field(default_factory=list)
    decoder_caches: list[KVCache] = field(default_factory=list)
    separator_caches: list[KVCache] = field(default_factory=list)
    z: Tensor | None = None  # [R, Z]
    previous_action: Tensor | None = None  # [R]
    previous_argument: Tensor | None = None  # [R]

    @property
    def running(self) -> list[int]:
        """Indices of the episodes still running."""
        return [i for i in range(len(self.goals)) if not self.done[i]]

    def note_subtask_end(self, i: int, cause: str) -> None:
        """Record why episode i's current subtask ended."""
        if len(self.subtask_causes) < len(self.goals):
            self.subtask_causes.extend([""] * (len(self.goals) - len(self.subtask_causes)))
        self.subtask_causes[i] = cause


class HierarchicalAgent:
    """Batched inference with the networks of a run folder."""

    def __init__(
        self,
        models: RunModels,
        config: AgentConfig | None = None,
        device: str | torch.device = "cpu",
        seed: int = 0,
    ) -> None:
        needed = ("separator", "skills", "prior")
        missing = [name for name in needed if getattr(models, name) is None]
        if missing:
            raise ValueError(f"the agent needs the trained {', '.join(missing)} network(s)")
        self.models = models
        self.config = config or models.config.agent
        self.device = torch.device(device)
        self.space = models.spaces.action
        chosen = self.config.boundary_threshold
        self.threshold = chosen if chosen is not None else models.boundary_threshold
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        interactions = torch.zeros(self.space.num_actions, dtype=torch.bool)
        interactions[list(self.space.interactions)] = True
        self.takes_argument = interactions.to(self.device)

    @classmethod
    def load(
        cls,
        run_dir: str | Path,
        device: str | torch.device = "cpu",
        config: AgentConfig | None = None,
        with_describer: bool = True,
    ) -> HierarchicalAgent:
        """The agent of a trained run (``with_describer=False``: low-level mode only)."""
        stages = ("separator", "skills", "prior", "describer")
        if not with_describer:
            stages = stages[:3]
        return cls(load_models(run_dir, device, stages), config, device)

    # ---- starting ---------------------------------------------------------------------------

    def start(
        self,
        goals: Sequence[str],
        instructions: Sequence[str] | None = None,
        prefixes: Sequence[Prefix | None] | None = None,
        episode_ids: Sequence[str] | None = None,
    ) -> AgentState:
        """Begin B episodes: the full agent, or with ``instructions`` the low-level policy
        (``episode_ids`` are not needed: a learned agent knows only the goal)."""
        del episode_ids
        count = len(goals)
        for name, given in (("instructions", instructions), ("prefixes", prefixes)):
            if given is not None and len(given) != count:
                raise ValueError(f"{len(given)} {name} for {count} goals")
        low_level = instructions is not None
        if not low_level and not self._plans_itself and self.models.describer is None:
            raise ValueError("this agent was loaded without a describer: pass instructions")
        prefix_list = list(prefixes) if prefixes is not None else [None] * count
        state = self._state_type(
            goals=list(goals),
            low_level=low_level,
            done=np.zeros(count, dtype=bool),
            reasons=[RUNNING] * count,
            instructions=[None] * count,
            plans=[list(p.instructions) if p is not None else [] for p in prefix_list],
            steps=np.zeros(count, dtype=np.int64),
            subtask_steps=np.zeros(count, dtype=np.int64),
            end_probability=np.zeros(count, dtype=np.float32),
            subtask_ended=np.zeros(count, dtype=bool),
            rows=list(range(count)),
            needs_instruction=np.ones(count, dtype=bool),
        )
        with torch.inference_mode():
            self._start_networks(state, prefix_list, instructions)
        if low_level:
            assert instructions is not None
            for i, text in enumerate(instructions):
                state.plans[i].append(text)
                state.instructions[i] = text
            self._set_skills(state, list(range(count)))
            state.needs_instruction[:] = False
        elif not self._plans_itself:
            state.planned = self._plan_ahead(state.goals, state.plans)
        return state

    _state_type: type[AgentState] = AgentState
    """The state class ``start`` makes (a subclass may carry more per-episode tensors)."""

    @property
    def _plans_itself(self) -> bool:
        """Whether the agent needs no describer (a flat policy)."""
        return False

    def _start_networks(
        self,
        state: AgentState,
        prefixes: list[Prefix | None],
        instructions: Sequence[str] | None,
    ) -> None:
        """Fresh caches and start tokens for every episode, then the expert prefixes fed."""
        goal_ids, goal_mask = self._text(state.goals)
        count = len(state.goals)
        state.separator_caches = self.models.separator.start(goal_ids, goal_mask)
        state.decoder_caches = self.models.skills.decoder.new_caches()
        state.z = torch.zeros(count, self.models.config.model.z_dim, device=self.device)
        state.previous_action = torch.full(
            (count,), self.models.skills.actions.start, device=self.device
        )
        state.previous_argument = torch.full((count,), NO_ARGUMENT, device=self.device)
        if any(p is not None and len(p) for p in prefixes):
            self._feed_prefixes(state, prefixes, goal_ids, goal_mask)

    def _feed_prefixes(
        self,
        state: AgentState,
        prefixes: list[Prefix | None],
        goal_ids: Tensor,
        goal_mask: Tensor,
    ) -> None:
        """Run the expert prefixes through decoder and separator caches in one batched pass."""
        skills, separator = self.models.skills, self.models.separator
        obs_shape = tuple(self.models.spaces.observation.shape)
        observations, actions, arguments, segments, lengths = [], [], [], [], []
        for prefix in prefixes:
            if prefix is None or len(prefix) == 0:  # one padded step, hidden by the mask
                observations.append(self._observations([np.zeros(obs_shape)], [0]))
                actions.append(torch.zeros(1, dtype=torch.long))
                arguments.append(torch.full((1,), NO_ARGUMENT))
                segments.append(torch.zeros(1, dtype=torch.long))
                lengths.append(0)
                continue
            ends = prefix.ends or (len(prefix) - 1,)
            observations.append(self._observations(prefix.observations, range(len(prefix))))
            actions.append(torch.as_tensor(np.asarray(prefix.actions, dtype=np.int64)))
            arguments.append(torch.as_tensor(np.asarray(prefix.arguments, dtype=np.int64)))
            segments.append(torch.as_tensor(segment_ids(ends, len(prefix))))
            lengths.append(len(prefix))
        obs = pad_sequences([o.to(self.device) for o in observations], 0)
        acts = pad_sequences([a.to(self.device) for a in actions], 0)
        args = pad_sequences([a.to(self.device) for a in arguments], NO_ARGUMENT)
        valid = padding_mask(lengths, acts.shape[1]).to(self.device)
        segs = pad_sequences(segments, -1).to(self.device)
        segs = torch.where(valid, segs, torch.full_like(segs, -1))
        num_segments = int(segs.max()) + 1
        use_goal = skills.encoder.use_goal
        posterior = skills.posterior(
            obs, acts, args, segs, num_segments,
            goal_ids if use_goal else None, goal_mask if use_goal else None,
        )  # fmt: skip
        previous, previous_args = previous_actions(acts, args, skills.actions.start)
        positions = torch.arange(acts.shape[1], device=self.device).expand_as(acts)
        skills.decode_extend(
            obs, previous, previous_args, positions, valid, posterior.mean, segs,
            state.decoder_caches,
        )  # fmt: skip
        separator.extend(obs, acts, args, positions, valid, state.separator_caches)
        lengths_t = torch.as_tensor(lengths, device=self.device)
        last = (lengths_t - 1).clamp(min=0)
        rows = torch.arange(len(lengths), device=self.device)
        has = lengths_t > 0
        assert state.previous_action is not None and state.previous_argument is not None
        state.previous_action = torch.where(has, acts[rows, last], state.previous_action)
        state.previous_argument = torch.where(has, args[rows, last], state.previous_argument)
        state.steps[:] = lengths

    # ---- acting -----------------------------------------------------------------------------

    def plan(self, state: AgentState) -> list[str | None]:
        """Give every running episode that needs one its next instruction; returns them all.

        An episode whose plan is over (or too long) is marked done here.
        """
        need = [i for i in state.running if state.needs_instruction[i]]
        if not need:
            return list(state.instructions)
        limit = self.config.max_subtasks
        fresh = []
        unplanned = [i for i in need if not self._planned_next_known(state, i)]
        if unplanned:
            assert self.models.describer is not None
            texts = self.models.describer.next_instructions(
                [state.goals[i] for i in unplanned], [state.plans[i] for i in unplanned]
            )
            for i, text in zip(unplanned, texts, strict=True):
                state.planned[i] = [*state.plans[i], text]
        for i in need:
            text = state.planned[i][len(state.plans[i])]
            if text is None:
                self._finish(state, i, END_OF_PLAN)
            elif len(state.plans[i]) >= limit:
                self._finish(state, i, MAX_SUBTASKS)
            else:
                state.plans[i].append(text)
                state.instructions[i] = text
                state.needs_instruction[i] = False
                state.subtask_steps[i] = 0
                fresh.append(i)
        if fresh:
            self._set_skills(state, fresh)
        return list(state.instructions)

    def act(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None = None,
        forced_arguments: Sequence[int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Actions [B] and object arguments [B] for the current observations of all B episodes.

        Episodes that are done (before or during this call) get action -1. A forced action
        (``forced_actions[i] >= 0``) is taken instead of the decoder's and enters the history;
        its subtask then ends only through ``end_subtask``.
        """
        count = len(state.goals)
        if len(observations) != count:
            raise ValueError(f"{len(observations)} observations for {count} episodes")
        if not state.low_level:
            self.plan(state)
        self._compact(state)
        actions = np.full(count, -1, dtype=np.int64)
        arguments = np.full(count, NO_ARGUMENT, dtype=np.int64)
        state.subtask_ended[:] = False
        if not state.rows:
            return actions, arguments
        rows = state.rows
        missing = [i for i in rows if observations[i] is None]
        if missing:
            raise ValueError(f"no observation for running episode(s) {missing}")
        with torch.inference_mode():
            chosen, chosen_args, forced = self._decide(
                state, observations, forced_actions, forced_arguments
            )
            probabilities = self._separate(state, observations, chosen, chosen_args)
        chosen_np, args_np = chosen.cpu().numpy(), chosen_args.cpu().numpy()
        for row, i in enumerate(rows):
            actions[i], arguments[i] = chosen_np[row], args_np[row]
            state.steps[i] += 1
            state.subtask_steps[i] += 1
            state.end_probability[i] = probabilities[row]
            if forced[row]:
                continue
            if probabilities[row] > self.threshold:
                self._end(state, i, SUBTASK_DONE)
            elif state.subtask_steps[i] >= self.config.max_subtask_steps:
                self._end(state, i, MAX_SUBTASK_STEPS)
        return actions, arguments

    def _decide(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        forced_actions: Sequence[int] | None,
        forced_arguments: Sequence[int] | None,
    ) -> tuple[Tensor, Tensor, np.ndarray]:
        """The greedy action and argument of each running episode, or the forced ones."""
        rows = state.rows
        assert state.previous_action is not None and state.previous_argument is not None
        obs = self._observations(observations, rows)[:, None]
        positions = torch.as_tensor(state.steps[rows], device=self.device)[:, None]
        action_logits, argument_logits = self._step_logits(state, obs, positions)
        chosen = action_logits[:, 0].argmax(-1)
        chosen_args = torch.full_like(chosen, NO_ARGUMENT)
        if argument_logits is not None:
            greedy = argument_logits[:, 0].argmax(-1)
            chosen_args = torch.where(self.takes_argument[chosen], greedy, chosen_args)
        forced = np.zeros(len(rows), dtype=bool)
        if forced_actions is not None:
            wanted = np.asarray(forced_actions, dtype=np.int64)[rows]
            forced = wanted >= 0
            given = np.full(len(rows), NO_ARGUMENT, dtype=np.int64)
            if forced_arguments is not None:
                given = np.asarray(forced_arguments, dtype=np.int64)[rows]
            use = torch.as_tensor(forced, device=self.device)
            chosen = torch.where(use, torch.as_tensor(wanted, device=self.device), chosen)
            chosen_args = torch.where(use, torch.as_tensor(given, device=self.device), chosen_args)
        state.previous_action, state.previous_argument = chosen, chosen_args
        return chosen, chosen_args, forced

    def _step_logits(
        self, state: AgentState, observations: Tensor, positions: Tensor
    ) -> tuple[Tensor, Tensor | None]:
        """Action [R, 1, A] and argument logits of one step of every running episode."""
        assert state.z is not None
        ones = torch.ones(len(state.rows), 1, dtype=torch.bool, device=self.device)
        return self.models.skills.decode_extend(
            observations, state.previous_action[:, None], state.previous_argument[:, None],
            positions, ones, state.z[:, None], torch.zeros_like(positions), state.decoder_caches,
        )  # fmt: skip

    def _separate(
        self,
        state: AgentState,
        observations: Sequence[np.ndarray | None] | np.ndarray,
        actions: Tensor,
        arguments: Tensor,
    ) -> np.ndarray:
        rows = state.rows
        obs = self._observations(observations, rows)[:, None]
        positions = torch.as_tensor(state.steps[rows], device=self.device)[:, None]
        ones = torch.ones(len(rows), 1, dtype=torch.bool, device=self.device)
        logits = self.models.separator.extend(
            obs, actions[:, None], arguments[:, None], positions, ones, state.separator_caches
        )
        return torch.sigmoid(logits[:, 0]).cpu().numpy()

    # ---- control ----------------------------------------------------------------------------

    def stop(self, state: AgentState, episodes: Sequence[int], reason: str = STOPPED) -> None:
        """Mark episodes as finished by the caller (environment done or over its limits)."""
        for i in episodes:
            if not state.done[i]:
                self._finish(state, i, reason)

    def end_subtask(self, state: AgentState, episodes: Sequence[int]) -> None:
        """End the current subtask of these episodes (the next ``act`` plans the next one)."""
        for i in episodes:
            if not state.done[i]:
                self._end(state, i, SUBTASK_DONE)

    def set_plans(self, state: AgentState, plans: Sequence[Sequence[str]]) -> None:
        """Follow ``plans`` (one list of instruction texts per episode) instead of the
        describer's; each plan ends after its last text (the plan oracle)."""
        if self._plans_itself:
            raise ValueError(f"{type(self).__name__} reads no plan: no plan oracle for it")
        if len(plans) != len(state.goals):
            raise ValueError(f"{len(plans)} plans for {len(state.goals)} episodes")
        state.planned = [
            [*done, *plan, None] for done, plan in zip(state.plans, plans, strict=True)
        ]

    def force_instruction(self, state: AgentState, episode: int, text: str) -> None:
        """Make episode ``episode`` follow ``text`` from its next step, as a new subtask.

        It replaces the current instruction if no step was taken under it; the describer then
        continues from the plan with ``text`` in it.
        """
        if state.done[episode]:
            raise ValueError(f"episode {episode} is done")
        if state.instructions[episode] is not None and state.subtask_steps[episode] == 0:
            state.plans[episode][-1] = text
        else:
            state.plans[episode].append(text)
        state.instructions[episode] = text
        state.needs_instruction[episode] = False
        state.subtask_steps[episode] = 0
        self._set_skills(state, [episode])

    # ---- offline ----------------------------------------------------------------------------

    def teacher_forced(
        self, episodes: Sequence[Episode], instructions: str = "plan", batch_size: int = 32
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Greedy (actions [T], arguments [T]) of each expert episode given the expert history,
        each ground-truth subtask decoded with the skill of ``instructions`` (plan, human,
        describer, or the diagnostics posterior and zero); used for the offline v_exact (see
        :func:`slhsp.evaluation.teacher_forcing.slhsp_teacher_forced`)."""
        from slhsp.evaluation.teacher_forcing import slhsp_teacher_forced

        return slhsp_teacher_forced(self.models, episodes, instructions, batch_size, self.device)

    # ---- internals --------------------------------------------------------------------------

    def _ids(self, texts: Sequence[str]) -> list[list[int]]:
        return encode_texts(
            self.models.tokenizer, list(texts), self.models.config.model.max_text_tokens
        )

    def _end(self, state: AgentState, i: int, reason: str) -> None:
        state.subtask_ended[i] = True
        state.note_subtask_end(i, reason)
        if state.low_level:
            self._finish(state, i, reason)
        else:
            state.needs_instruction[i] = True

    def _finish(self, state: AgentState, i: int, reason: str) -> None:
        state.done[i] = True
        state.reasons[i] = reason
        state.needs_instruction[i] = False

    def _compact(self, state: AgentState) -> None:
        """Drop finished episodes from the batched caches."""
        keep = [row for row, i in enumerate(state.rows) if not state.done[i]]
        if len(keep) == len(state.rows):
            return
        index = torch.as_tensor(keep, dtype=torch.long, device=self.device)
        for cache in (*state.decoder_caches, *state.separator_caches):
            cache.select(index)
        assert state.z is not None and state.previous_action is not None
        assert state.previous_argument is not None
        state.z = state.z.index_select(0, index)
        state.previous_action = state.previous_action.index_select(0, index)
        state.previous_argument = state.previous_argument.index_select(0, index)
        state.rows = [state.rows[row] for row in keep]

    def _set_skills(self, state: AgentState, episodes: Sequence[int]) -> None:
        """Skills z of the current instructions of these episodes (prior mean or sample)."""
        where = {i: row for row, i in enumerate(state.rows)}
        rows = [where[i] for i in episodes if i in where]
        if not rows:
            return
        texts = [state.instructions[state.rows[r]] or "" for r in rows]
        with torch.inference_mode():
            ids, mask = self._text(texts)
            prior = self.models.prior(ids, mask)
            if self.config.sample_skill:
                noise = torch.randn(prior.mean.shape, generator=self.generator, device=self.device)
                z = prior.mean + prior.stddev * noise
            else:
                z = prior.mean
            assert state.z is not None
            state.z[torch.as_tensor(rows, device=self.device)] = z

    def _plan_ahead(self, goals: list[str], plans: list[list[str]]) -> list[list[str | None]]:
        """Each episode's greedy plan after ``plans``, in batched describer calls."""
        describer = self.models.describer
        assert describer is not None
        planned: list[list[str | None]] = [list(p) for p in plans]
        open_rows = list(range(len(goals)))
        batch = 256
        for _ in range(self.config.max_subtasks + 1):
            if not open_rows:
                break
            still = []
            for start in range(0, len(open_rows), batch):
                chunk = open_rows[start : start + batch]
                texts = describer.next_instructions(
                    [goals[i] for i in chunk],
                    [list(planned[i]) for i in chunk],  # type: ignore[misc]
                )
                for i, text in zip(chunk, texts, strict=True):
                    planned[i].append(text)
                    if text is not None and len(planned[i]) <= self.config.max_subtasks:
                        still.append(i)
            open_rows = still
        return planned

    def _planned_next_known(self, state: AgentState, i: int) -> bool:
        planned, done = state.planned[i], state.plans[i]
        return len(planned) > len(done) and planned[: len(done)] == done

    def _text(self, texts: Sequence[str]) -> tuple[Tensor, Tensor]:
        ids, mask = collate_text(self._ids(texts))
        return ids.to(self.device), mask.to(self.device)

    def _observations(
        self, observations: Sequence[np.ndarray | None] | np.ndarray, rows: Sequence[int]
    ) -> Tensor:
        stacked = np.stack([np.asarray(observations[i]) for i in rows])
        if self.models.spaces.observation.kind == "categorical":
            return torch.as_tensor(stacked.astype(np.int64, copy=False), device=self.device)
        return torch.as_tensor(stacked, dtype=torch.float32, device=self.device)


# ---- running episodes --------------------------------------------------------------------
# Batches of whole episodes run through :func:`slhsp.evaluation.online.run_tasks`, the one
# lockstep loop that ``slhsp evaluate`` uses too.


def act_in_gym(
    agent: HierarchicalAgent,
    env: Any,
    goal: str | None = None,
    max_steps: int = 1000,
    to_action: Callable[[int, int], Any] | None = None,
    **reset_kwargs: Any,
) -> tuple[list[tuple[int, int]], float, AgentState]:
    """Run the agent for one episode of a gymnasium env whose observation is the spec array.

    ``goal`` defaults to ``info["goal"]`` of ``env.reset(**reset_kwargs)`` (the ALFRED gym env
    returns it there). ``to_action(action, argument)`` builds the env's action; the default is
    the action id when the action space has no arguments, else ``[action, argument]`` with
    argument 0 for actions that take none (as ``MultiDiscrete`` needs). Returns the actions
    taken, the summed reward and the final agent state. Example::

        import gymnasium, slhsp.envs.alfred.gym_env
        env = gymnasium.make("slhsp/AlfredSym-v0", split="valid_unseen")
        taken, reward, state = act_in_gym(HierarchicalAgent.load("runs/cpu"), env, seed=0)
    """
    convert = to_action or (
        (lambda a, g: np.array([a, max(g, 0)])) if agent.space.num_arguments else (lambda a, g: a)
    )
    observation, info = env.reset(**reset_kwargs)
    if goal is None:
        if "goal" not in info:
            raise ValueError("the env's reset info has no 'goal': pass goal=...")
        goal = str(info["goal"])
    state = agent.start([goal])
    taken: list[tuple[int, int]] = []
    total = 0.0
    for _ in range(max_steps):
        actions, arguments = agent.act(state, [observation])
        if state.done[0] and actions[0] < 0:
            break
        taken.append((int(actions[0]), int(arguments[0])))
        observation, reward, terminated, truncated, _ = env.step(convert(actions[0], arguments[0]))
        total += float(reward)
        if terminated or truncated:
            agent.stop(state, [0])
            break
    return taken, total, state
