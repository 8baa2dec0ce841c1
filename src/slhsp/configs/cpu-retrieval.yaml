# cpu-retrieval: cpu-scene with a describer by retrieval (docs/beyond.md, "A describer by
# retrieval"): the next instruction is the one the annotated plans of the nearest goals
# (TF-IDF over the delexicalised goal's words) continue with, among the plans that agree with
# the instructions so far. Nothing is optimised: the ann subset's plans are the describer.
# Measured against cpu-scene's T5 describer in session 20 (docs/results.md).
# Since session 22 two more choices (docs/beyond.md, "Plans the objects allow" and
# "Replanning"): neighbour plans that ask what their objects cannot do take no part in the
# vote, and with a navigator the describer rewrites a step whose object the room lacks.
# describer.affordances=false agent.replan_steps=false give sessions 20-21's preset.
base: cpu-scene
describer:
  kind: retrieval
  neighbours: 5
  affordances: true
agent:
  replan_steps: true
