# paper: the hyper-parameters of the paper (section 4.4) on symbolic ALFRED.
# Stated there: width 768 for the language and action embeddings, 2 layers and 8 heads in every
# transformer, 20 epochs with batch size 8, AdamW at 1e-4 decayed to 1e-5 after 10 epochs,
# beta = 0.01, and a fine-tuned t5-small describer. Not stated (our choices): feed-forward
# width (4 x 768), dropout 0.1, z_dim 64, the tokenizer size, and using the same optimisation
# for the separator and the describer. The paper fine-tunes a pretrained t5-small: point
# describer.pretrained at a local copy (nothing is downloaded); without one, a T5 with
# t5-small's shape is trained from scratch. Use trainer.device=cuda on a GPU.
data:
  env: alfred
  train: data/alfred/train.npz
  valid:
    valid_seen: data/alfred/valid_seen.npz
    valid_unseen: data/alfred/valid_unseen.npz
  seg_percent: 10
  ann_percent: 10
model:
  d_model: 768
  n_layers: 2
  n_heads: 8
  d_ff: 3072
  dropout: 0.1
  z_dim: 64
  max_text_tokens: 64
  vocab_size: 4000
separator:
  epochs: 20
  batch_size: 8
  lr: 0.0001
  lr_final: 0.00001
  decay_epoch: 10
skills:
  epochs: 20
  batch_size: 8
  lr: 0.0001
  lr_final: 0.00001
  decay_epoch: 10
  beta: 0.01
prior:
  epochs: 20
  batch_size: 8
  lr: 0.0001
  lr_final: 0.00001
  decay_epoch: 10
describer:
  epochs: 20
  batch_size: 8
  lr: 0.0001
  lr_final: 0.00001
  decay_epoch: 10
  pretrained: null
  d_model: 512
  n_layers: 6
  n_heads: 8
  d_ff: 2048
  max_new_tokens: 32
# the baselines' own sections: their policy is optimised as the skill decoder is, their
# labeler is a T5 sized and optimised as the describer is (what the paper's comparison needs)
policy:
  epochs: 20
  batch_size: 8
  lr: 0.0001
  lr_final: 1.0e-05
  decay_epoch: 10
labeler:
  epochs: 20
  batch_size: 8
  lr: 0.0001
  lr_final: 1.0e-05
  decay_epoch: 10
  pretrained: null
  d_model: 512
  n_layers: 6
  n_heads: 8
  d_ff: 2048
  max_new_tokens: 32
trainer:
  checkpoint_every: 1000
  log_every: 50
