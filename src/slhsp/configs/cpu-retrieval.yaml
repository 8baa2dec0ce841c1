# cpu-retrieval: cpu-scene with a describer by retrieval (docs/beyond.md, "A describer by
# retrieval"): the next instruction is the one the annotated plans of the nearest goals
# (TF-IDF over the delexicalised goal's words) continue with, among the plans that agree with
# the instructions so far. Nothing is optimised: the ann subset's plans are the describer.
# Measured against cpu-scene's T5 describer in session 20 (docs/results.md).
base: cpu-scene
describer:
  kind: retrieval
  neighbours: 5
