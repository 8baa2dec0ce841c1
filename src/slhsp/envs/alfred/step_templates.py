"""ALFRED's step instructions as templates (``data.step_texts=templates``, beyond the paper).

The paper plans navigation as "Go to the X" (section 4.1) and every other step in the words of
its human annotation. With templates every annotated subtask gets a plan text of the same
kind, read from the expert's own actions in it:

===============  ==========================================
subgoal          template
===============  ==========================================
PickupObject     Pick up the <object picked up>
PutObject        Put the <object in hand> in the <receptacle>
HeatObject       Heat the <object in hand>
CoolObject       Cool the <object in hand>
CleanObject      Clean the <object in hand>
SliceObject      Slice the <object sliced>
ToggleObject     Turn on the <object switched on>
===============  ==========================================

Objects are named as the navigation templates name them (``human_name``). A subtask whose
actions do not give its template keeps its annotation's words; an unannotated subtask (no
instruction) gets none, so the sparse split hides templates exactly as it hides instructions.
"""

from __future__ import annotations

from dataclasses import replace

from slhsp.data.episode import Episode, Subtask
from slhsp.envs.alfred.actions import PICKUP, PUT, SLICE, TOGGLE_ON
from slhsp.envs.alfred.objects import CLASSES, human_name

_IN_HAND = {"HeatObject": "Heat", "CoolObject": "Cool", "CleanObject": "Clean"}
_ACTED = {"PickupObject": (PICKUP, "Pick up"), "SliceObject": (SLICE, "Slice"),
          "ToggleObject": (TOGGLE_ON, "Turn on")}  # fmt: skip


def step_templates(episode: Episode) -> Episode:
    """``episode`` with a template for every annotated subtask that has none yet."""
    held: str | None = None  # the class in hand before each step
    held_at = []
    for action, argument in zip(episode.actions, episode.action_args, strict=True):
        held_at.append(held)
        if action == PICKUP:
            held = CLASSES[int(argument)]
        elif action == PUT:
            held = None
    subtasks = tuple(_with_template(s, episode, held_at[s.start]) for s in episode.subtasks)
    return replace(episode, subtasks=subtasks)


def _with_template(subtask: Subtask, episode: Episode, held: str | None) -> Subtask:
    if subtask.instruction is None or subtask.template is not None:
        return subtask
    template = _template(subtask, episode, held)
    return replace(subtask, template=template) if template else subtask


def _template(subtask: Subtask, episode: Episode, held: str | None) -> str | None:
    span = range(subtask.start, subtask.end + 1)
    arguments = {int(episode.actions[t]): int(episode.action_args[t]) for t in reversed(span)}
    if subtask.kind in _IN_HAND:
        return f"{_IN_HAND[subtask.kind]} the {human_name(held)}" if held else None
    if subtask.kind in _ACTED:
        action, verb = _ACTED[subtask.kind]
        if action not in arguments:
            return None
        return f"{verb} the {human_name(CLASSES[arguments[action]])}"
    if subtask.kind == "PutObject" and held and PUT in arguments:
        return f"Put the {human_name(held)} in the {human_name(CLASSES[arguments[PUT]])}"
    return None
