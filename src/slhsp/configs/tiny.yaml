# tiny: every stage on a few BabyAI episodes, for the tests (the whole pipeline in seconds).
data:
  env: babyai
  seg_percent: 50
  ann_percent: 50
model:
  d_model: 32
  n_layers: 1
  n_heads: 2
  d_ff: 64
  dropout: 0.0
  z_dim: 8
  vocab_size: 200
separator:
  epochs: 2
  batch_size: 8
  lr: 0.001
  lr_final: 0.001
skills:
  epochs: 2
  batch_size: 8
  lr: 0.001
  lr_final: 0.001
prior:
  epochs: 2
  batch_size: 16
  lr: 0.001
  lr_final: 0.001
describer:
  epochs: 2
  batch_size: 16
  lr: 0.001
  lr_final: 0.001
  d_model: 32
  n_layers: 1
  n_heads: 2
  d_ff: 64
  max_new_tokens: 16
# the baselines' own sections: their policy is optimised as the skill decoder is, their
# labeler is a T5 sized and optimised as the describer is (what the paper's comparison needs)
policy:
  epochs: 2
  batch_size: 8
  lr: 0.001
  lr_final: 0.001
labeler:
  epochs: 2
  batch_size: 16
  lr: 0.001
  lr_final: 0.001
  d_model: 32
  n_layers: 1
  n_heads: 2
  d_ff: 64
  max_new_tokens: 16
trainer:
  checkpoint_every: 1000
  log_every: 10
  progress: false
  tensorboard: false
agent:
  max_subtask_steps: 40
  max_subtasks: 8
