"""The baselines of paper 4.2, trained and evaluated by the same code as SLHSP.

- ``seq2seq``: a flat goal-conditioned policy p(a_t | I, o_1:t, a_1:t-1);
- ``seq2seq2seq``: SLHSP's describer and separator with an instruction-conditioned policy
  p(a_t | g_j, o_1:t, a_1:t-1) in place of the skill prior and decoder;
- ``pseudo_label``: in the manner of (SL)^3, the separator segments the unannotated
  trajectories, a labeler trained on the annotated subset names the segments, and
  seq2seq2seq's policy and describer learn from real plus pseudo labels.

``train_baseline(config, run_dir)`` trains ``config.method`` into a run folder laid out as
SLHSP's (``stages.py``); ``load_baseline(run_dir, method)`` gives its agent, which satisfies
``slhsp.policy.Policy`` (``agent.py``).
"""

from slhsp.baselines.agent import FlatAgent, InstructionAgent, InstructionState, load_baseline
from slhsp.baselines.stages import BASELINE_STAGES, train_baseline

__all__ = [
    "BASELINE_STAGES",
    "FlatAgent",
    "InstructionAgent",
    "InstructionState",
    "load_baseline",
    "train_baseline",
]
