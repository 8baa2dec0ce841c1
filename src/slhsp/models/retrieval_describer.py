"""A describer by retrieval (``describer.kind=retrieval``, beyond the paper).

The paper's describer is "only an example; it can be replaced with a broad set of policies"
(section 3.4). This one keeps the annotated plans of D_ann as they are and plans by analogy:
the next instruction is the one the plans of the nearest annotated goals continue with, among
the plans that agree with the instructions written so far.

- Goals are compared by TF-IDF over their words and word pairs (cosine similarity); with
  ``delexicalize`` the objects a goal names are placeholders first (``slhsp.envs.lexicon``), so
  "Put a heated egg in the bin" is near "Put a heated apple in the fridge".
- Among the annotated plans whose first steps (filled with the query goal's objects) are the
  instructions so far, the ``neighbours`` most similar goals vote, each with its similarity,
  for the rest of their plan; the next instruction is the first step of the winning rest (the
  end of the plan when it is empty). Voting for whole rests keeps a plan coherent across steps.
- A plan that names a placeholder the query goal lacks cannot be filled and takes no part.
- When no annotated plan agrees with the instructions so far (a forced instruction), the
  plans that contain the last instruction vote for what follows it; when none does, the plan
  ends.
- A text to avoid (``avoid``: the agent replans a step it could not do,
  ``agent.replan_absent``) is never written: the neighbours are then the nearest plans that
  agree and go on otherwise.
- With ``affordances`` a plan whose filled steps ask what their objects cannot do ("pick up
  the counter": ``Lexicon.plausible``) takes no part either, unless no other plan agrees.

Nothing is optimised: the plans (goal and plan texts, as JSON) are the stage's weights, a
``uint8`` buffer, so that they are written, hashed and loaded as every other stage's weights.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from sklearn.feature_extraction.text import TfidfVectorizer
from torch import nn

from slhsp.config import DescriberConfig
from slhsp.data.text import normalize_text
from slhsp.envs.grounding import Grounding, ObservationReader
from slhsp.envs.lexicon import PLACEHOLDERS, Lexicon, Slot

SPEC_FILE = "retrieval.json"
"""The spec of a retrieval describer in the run's ``describer_spec`` folder."""
KIND = "retrieval"
_TOKENS = r"<o\d+>|[a-z]+"
_KEPT = 4096  # goals whose ranking is kept (a goal is asked once per step); x64 filled steps


class RetrievalError(ValueError):
    """The annotated plans cannot make a retrieval describer (none, or a bad spec)."""


@dataclass(frozen=True)
class _Index:
    """The annotated plans as the query side needs them (built once per lexicon)."""

    vectorizer: TfidfVectorizer
    goals: object  # sparse [plans, terms], rows of unit length
    plans: tuple[tuple[str, ...], ...]  # delexicalised where the describer is, normalised
    placeholders: tuple[frozenset[str], ...]  # the placeholders each plan names


class RetrievalDescriber(nn.Module):
    """pi_de(g_j | g_1:j-1, I) by retrieval from the annotated plans (module docstring)."""

    grounded = False

    def __init__(
        self,
        plans: Sequence[tuple[str, Sequence[str]]],
        neighbours: int,
        delexicalize: bool,
        affordances: bool = False,
    ) -> None:
        super().__init__()
        if not plans:
            raise RetrievalError("a retrieval describer needs at least one annotated plan")
        if neighbours < 1:
            raise RetrievalError(f"describer.neighbours must be >= 1, got {neighbours}")
        self.neighbours = neighbours
        self.delexicalize = delexicalize
        self.affordances = affordances
        self.lexicon: Lexicon | None = None  # set by training.run.attach_environment
        self.names_objects = False
        self.observation_reader: ObservationReader | None = None
        data = json.dumps([[goal, list(steps)] for goal, steps in plans]).encode()
        self.register_buffer("memory", torch.frombuffer(bytearray(data), dtype=torch.uint8))
        self._index: _Index | None = None
        self._indexed_for: tuple[int, bool, int] | None = None
        self._ranking: dict[str, tuple[tuple[Slot, ...], np.ndarray, np.ndarray]] = {}
        self._fills: dict[tuple[str, tuple[Slot, ...]], str] = {}
        self._plausibility: dict[tuple[str, ...], bool] = {}

    # ---- building, saving, loading -------------------------------------------------------

    @classmethod
    def build(
        cls, config: DescriberConfig, plans: Sequence[tuple[str, Sequence[str]]]
    ) -> RetrievalDescriber:
        """A retrieval describer holding ``plans`` (goal, plan texts) of the ann subset."""
        return cls(plans, config.neighbours, config.delexicalize, config.affordances)

    def save_spec(self, folder: Path) -> None:
        """Write what ``from_spec`` needs to shape an empty describer for the weights."""
        folder.mkdir(parents=True, exist_ok=True)
        spec = {"kind": KIND, "memory_bytes": int(self.memory.numel())}
        (folder / SPEC_FILE).write_text(json.dumps(spec) + "\n")

    @classmethod
    def from_spec(cls, folder: Path, config: DescriberConfig) -> RetrievalDescriber:
        """An empty describer of the saved size (load its weights next)."""
        path = folder / SPEC_FILE
        if not path.is_file():
            raise FileNotFoundError(f"{folder}: no retrieval describer spec ({SPEC_FILE})")
        try:
            size = int(json.loads(path.read_text())["memory_bytes"])
        except (ValueError, KeyError, TypeError) as error:
            raise RetrievalError(f"{path}: not a retrieval describer spec ({error})") from None
        describer = cls([("", [])], config.neighbours, config.delexicalize, config.affordances)
        describer.memory = torch.zeros(size, dtype=torch.uint8)
        return describer

    def plans(self) -> list[tuple[str, list[str]]]:
        """The annotated (goal, plan texts) it retrieves from."""
        rows = json.loads(bytes(self.memory.cpu().numpy().tobytes()).decode())
        return [(str(goal), [str(s) for s in steps]) for goal, steps in rows]

    # ---- planning -----------------------------------------------------------------------

    @torch.no_grad()
    def next_instructions(
        self,
        goals: Sequence[str],
        previous: Sequence[Sequence[str]],
        sample: bool = False,
        groundings: Sequence[Grounding | None] | None = None,
        avoid: Sequence[str | None] | None = None,
    ) -> list[str | None]:
        """The next instruction of each episode; None = end of plan. ``sample`` and
        ``groundings`` are accepted for the describers' common interface and not read (the
        vote is deterministic); a text in ``avoid`` is never chosen."""
        index = self._built_index()
        avoided = avoid if avoid is not None else [None] * len(goals)
        return [
            self._next(index, goal, list(done), skip)
            for goal, done, skip in zip(goals, previous, avoided, strict=True)
        ]

    def _next(self, index: _Index, goal: str, done: list[str], avoid: str | None) -> str | None:
        slots, order, similarity = self._ranked(index, goal)
        wanted = tuple(normalize_text(t) for t in done)
        size = len(wanted)
        skipped = normalize_text(avoid) if avoid is not None else None
        rules = self._plausible if self.affordances and self.lexicon is not None else None
        voters = _Voters(self.neighbours, wanted, skipped, rules)
        for row in order:  # the nearest plans that agree with the instructions so far
            steps = index.plans[row]
            if len(steps) < size or any(
                self._filled_step(step, slots) != want
                for step, want in zip(steps, wanted, strict=False)
            ):
                continue
            if voters.add(self._filled_plan(index, row, slots)[size:], float(similarity[row])):
                break
        if not voters.found() and wanted:  # none agrees: what follows the last instruction
            for row in order:
                plan = self._filled_plan(index, row, slots)
                if wanted[-1] in plan:
                    rest = plan[plan.index(wanted[-1]) + 1 :]
                    if voters.add(rest, float(similarity[row])):
                        break
        rests = voters.chosen()
        votes: dict[tuple[str, ...], float] = {}
        for rest, weight in rests:
            votes[rest] = votes.get(rest, 0.0) + weight
        if not votes:
            return None
        best = max(votes, key=lambda rest: votes[rest])  # the first seen among equal votes
        return best[0] if best else None

    def _plausible(self, plan: tuple[str, ...]) -> bool:
        """Whether ``plan`` passes the lexicon's affordance rules (kept per plan)."""
        assert self.lexicon is not None
        known = self._plausibility.get(plan)
        if known is None:
            if len(self._plausibility) >= _KEPT * 64:
                self._plausibility.clear()
            known = self._plausibility[plan] = self.lexicon.plausible(plan)
        return known

    def _ranked(self, index: _Index, goal: str) -> tuple[tuple[Slot, ...], np.ndarray, np.ndarray]:
        """``goal``'s slots, the rows of the plans it can fill, most similar goal first, and
        every plan's similarity (kept for the goal's later steps)."""
        cached = self._ranking.get(goal)
        if cached is not None:
            return cached
        slots = self._slots(goal)
        query = index.vectorizer.transform([self._delexicalized(goal, slots)])
        similarity = np.asarray((index.goals @ query.T).todense()).ravel()
        usable = {s.placeholder for s in slots}
        order = np.array(
            [r for r in np.argsort(-similarity, kind="stable") if index.placeholders[r] <= usable],
            dtype=np.int64,
        )
        if len(self._ranking) >= _KEPT:
            self._ranking.clear()
        self._ranking[goal] = (slots, order, similarity)
        return self._ranking[goal]

    def _filled_plan(self, index: _Index, row: int, slots: tuple[Slot, ...]) -> tuple[str, ...]:
        """Plan ``row`` with its placeholders filled by ``slots``."""
        return tuple(self._filled_step(step, slots) for step in index.plans[row])

    def _filled_step(self, step: str, slots: tuple[Slot, ...]) -> str:
        """One delexicalised step filled by ``slots`` (kept per step and the slots it names:
        the same few steps recur in every plan)."""
        if "<o" not in step or self.lexicon is None:
            return step
        named = tuple(s for s in slots if s.placeholder in step)
        filled = self._fills.get((step, named))
        if filled is None:
            if len(self._fills) >= _KEPT * 64:
                self._fills.clear()
            text = self.lexicon.relexicalize(step, named, names=self.names_objects)
            filled = self._fills[(step, named)] = normalize_text(text)
        return filled

    # ---- texts ----------------------------------------------------------------------------

    def _slots(self, goal: str) -> tuple[Slot, ...]:
        if not self.delexicalize or self.lexicon is None:
            return ()
        return self.lexicon.slots(goal)

    def _delexicalized(self, text: str, slots: tuple[Slot, ...]) -> str:
        if not slots or self.lexicon is None:
            return normalize_text(text)
        return normalize_text(self.lexicon.delexicalize(text, slots))

    def _built_index(self) -> _Index:
        """The index of the annotated plans for the lexicon now attached."""
        key = (id(self.lexicon), self.names_objects, int(self.memory.numel()))
        if self._index is None or self._indexed_for != key:
            goals, plans, placeholders = [], [], []
            for goal, steps in self.plans():
                slots = self._slots(goal)
                goals.append(self._delexicalized(goal, slots))
                plan = tuple(self._delexicalized(s, slots) for s in steps)
                plans.append(plan)
                placeholders.append(frozenset(p for p in PLACEHOLDERS for s in plan if p in s))
            vectorizer = TfidfVectorizer(
                token_pattern=_TOKENS, ngram_range=(1, 2), sublinear_tf=True, lowercase=True
            )
            matrix = vectorizer.fit_transform(goals)
            self._index = _Index(vectorizer, matrix, tuple(plans), tuple(placeholders))
            self._indexed_for = key
            self._ranking, self._fills = {}, {}
        return self._index


class _Voters:
    """The rests of the nearest agreeing plans that vote for the next instruction: the first
    ``neighbours`` that do not start with the avoided text, the plausible ones first (the
    implausible ones vote only when no plausible one was found; without ``plausible`` every
    rest is)."""

    def __init__(
        self,
        neighbours: int,
        done: tuple[str, ...],
        avoided: str | None,
        plausible: Callable[[tuple[str, ...]], bool] | None,
    ) -> None:
        self.neighbours, self.done, self.avoided = neighbours, done, avoided
        self.plausible = plausible
        self.kept: list[tuple[tuple[str, ...], float]] = []
        self.implausible: list[tuple[tuple[str, ...], float]] = []

    def add(self, rest: tuple[str, ...], weight: float) -> bool:
        """Count ``rest`` in (unless avoided); whether enough plausible ones are in."""
        if rest and rest[0] == self.avoided:
            return False  # the neighbours are the nearest plans that go on otherwise
        if self.plausible is None or self.plausible(self.done + rest):
            self.kept.append((rest, weight))
        elif len(self.implausible) < self.neighbours:
            self.implausible.append((rest, weight))
        return len(self.kept) == self.neighbours

    def found(self) -> bool:
        """Whether any plan votes."""
        return bool(self.kept or self.implausible)

    def chosen(self) -> list[tuple[tuple[str, ...], float]]:
        """The voters: the plausible rests, else the implausible ones."""
        return self.kept or self.implausible
