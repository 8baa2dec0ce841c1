"""Evaluation of any trained policy: the paper's metrics offline and online (section 4.5).

Modules, in the order the work flows:

- ``metrics``: TaskOutcome / SubtaskOutcome / ActionMatch and ``v_task``, PLW, ``v_subtask``,
  ``v_exact`` as plain functions;
- ``teacher_forcing``: SLHSP's teacher-forced predictions (each subtask's z from the prior);
- ``offline``: exact matches of any policy's teacher-forced predictions (``v_exact``, Eq. 12);
- ``online``: lockstep rollouts of whole tasks and of subtasks after their expert prefix;
- ``navigation``: the "+nav" variant (a navigator executes navigation instructions);
- ``environments``, ``parallel``: environments by name, worker processes over fixed chunks;
- ``scripted``: the expert replayed and random actions, the bounds any policy lies between;
- ``report``, ``runner``: the files of ``slhsp evaluate`` and the command's library side.
"""
