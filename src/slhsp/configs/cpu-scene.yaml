# cpu-scene: cpu-plus with a low level trained for where the `scene` navigator leaves it
# (docs/beyond.md, "A separator with hindsight" and "Renavigated demonstrations"):
# - D is segmented by the separator's hindsight head, which reads the step after each boundary
#   (online the agent still ends subtasks with the causal end head);
# - the skill VAE and prior also learn from the train trajectories replayed with the scene
#   navigator's paths in place of the expert's Go tos (`slhsp data alfred --split train
#   --renavigate --out data/alfred/train-scene.npz`), each annotated exactly when its expert
#   trajectory is;
# - the skill VAE trains as many steps as cpu's does on ALFRED train (8 epochs of 6,574
#   trajectories in batches of 16), so the extra trajectories add data, not compute;
# - the describer is delexicalised: the objects the goal names are placeholders in its input
#   and output, filled back with the class names the templates use (measured to help with the
#   `scene` navigator in session 19, docs/results.md).
base: cpu-plus
describer:
  delexicalize: true
data:
  renavigated: data/alfred/train-scene.npz
separator:
  hindsight: true
skills:
  max_steps: 3288
