# cpu-plus: the cpu preset with this project's additions beyond the paper (README, "Beyond the
# paper"): a closed-loop describer grounded in what the agent observed and how each instruction
# ended, and a skill prior that also reads the observation where its subtask starts. Everything
# else, data, sizes and optimisation, is the cpu preset's.
base: cpu
prior:
  observation: true  # p(z | g, o_m) instead of p(z | g)
describer:
  grounded: true  # pi_de(g_j | g_1:j-1, verdicts, observed so far, I), one step at a time
  retry_fraction: 0.2
  max_input_tokens: 256  # the summary of what was seen makes the input longer
