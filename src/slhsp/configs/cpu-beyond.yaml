# cpu-beyond (issue 13's preset): what this project has measured to help, together.
# cpu-retrieval's training (plans in templates, hindsight segmentation, demonstrations
# renavigated by the scene navigator, a describer by retrieval with affordance rules and
# replanning of every step the room lacks) with the cpu preset's agent of session 31 and two
# more agent settings of session 33 (docs/beyond.md):
# - a Go to the skills walk ends where the observation shows in reach what the next step acts
#   on (agent.arrival=in_reach_only);
# - interactions act on a class their action applies to and the instruction names
#   (agent.arguments_afford, agent.arguments_named);
# - a Go to that ends with the next step's object out of reach is followed by another place
#   the describer writes (agent.replan_unreached=2);
# - a movement the observation shows would fail (a MoveAhead into a wall, a LookDown past the
#   camera's limit) is not chosen, the policy's best other action is (agent.feasible_moves);
# - a subtask may take 100 steps, not 60, so that a walked Go to searches longer
#   (agent.max_subtask_steps; chosen on valid_seen, where 150 adds nothing: docs/results.md).
# Every difference from cpu-retrieval is an evaluation-time agent setting: a cpu-retrieval run
# evaluated with these settings is a cpu-beyond run.
base: cpu-retrieval
agent:
  max_subtask_steps: 100
  arrival: in_reach_only
  arguments_afford: true
  arguments_named: true
  replan_unreached: 2
  feasible_moves: true
