# cpu-plus: the cpu preset with what this project adds beyond the paper and has measured to help
# (README, "Beyond the paper"): every annotated step is planned as a template read from the
# expert's actions, not only navigation ("Heat the apple" where the paper keeps the annotator's
# words). The other additions (a grounded describer, a skill prior that reads the observation,
# a delexicalised describer) are config choices measured not to help yet (docs/results.md).
# Everything else, data, sizes and optimisation, is the cpu preset's.
base: cpu
data:
  step_texts: templates  # the describer writes templates, the skill prior learns from them
# the paper's describer input and cpu's describer before session 26, with which cpu-plus,
# cpu-scene and cpu-retrieval were measured (cpu's own describer writes the plan in its decoder)
describer:
  history: input
  epochs: 8
  decay_epoch: 6
  max_steps: 4100
agent:
  plan_beams: 1  # the paper's input writes one instruction at a time: a greedy plan
  # cpu's agent before session 31, with which cpu-plus, cpu-scene and cpu-retrieval were measured
  arrival: separator
  arguments_afford: false
  arguments_named: false
  replan_unreached: 0
