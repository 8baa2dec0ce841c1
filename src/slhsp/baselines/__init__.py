"""The baselines of paper 4.2, trained and evaluated by the same code as SLHSP.

- ``seq2seq``: a flat goal-conditioned policy p(a_t | I, o_1:t, a_1:t-1);
- ``seq2seq2seq``: SLHSP's describer and separator with an instruction-conditioned policy
  p(a_t | g_j, o_1:t, a_1:t-1) in place of the skill prior and decoder;
- ``pseudo_label``: in the manner of (SL)^3, the separator segments the unannotated
  trajectories, a labeler trained on the annotated subset names the segments, and
  seq2seq2seq's policy and describer learn from real plus pseudo labels.

Their ``Method`` records are in ``methods.py``; ``stages.py`` trains them into a run folder laid
out as SLHSP's; ``agent.py`` gives their agents: the lockstep agent with the text-conditioned
policy as its controller.
"""
