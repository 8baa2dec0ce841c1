# cpu: the whole pipeline on symbolic ALFRED train (10 % annotations) in under an hour on 2 cores.
# max_steps: the step counts of the 10 % setting, so that 20-100 % seg or ann cost about the same
# (fewer epochs over more trajectories); they do not change the 10 % setting.
data:
  env: alfred
  train: data/alfred/train.npz
  valid:
    valid_seen: data/alfred/valid_seen.npz
    valid_unseen: data/alfred/valid_unseen.npz
  seg_percent: 10
  ann_percent: 10
model:
  d_model: 128
  n_layers: 2
  n_heads: 4
  d_ff: 256
  dropout: 0.1
  z_dim: 32
  max_text_tokens: 48
  vocab_size: 2000
separator:
  epochs: 8
  batch_size: 16
  lr: 0.001
  lr_final: 0.0001
  decay_epoch: 6
  max_steps: 1100
skills:
  epochs: 8
  batch_size: 16
  lr: 0.001
  lr_final: 0.0001
  decay_epoch: 6
  beta: 0.01
prior:
  epochs: 20
  batch_size: 64
  lr: 0.001
  lr_final: 0.0001
  decay_epoch: 15
  max_steps: 4400
  # not the paper's float32: bfloat16 where the CPU computes it natively (else float32), as the
  # describer; the skill prior ends the pipeline's longer process. Offline v_exact moves by
  # +0.02 to +0.06 points on seeds 0-2 (docs/results.md, session 25)
  precision: auto
describer:
  # not the paper's input (the goal and the instructions so far joined): the T5 reads the goal
  # and its decoder writes the whole plan, one example per plan, 40 epochs (2680 steps) where the
  # paper's input had 8 (4048 steps). Teacher-forced exact match 21.9 -> 30.0 (vs), 24.5 -> 35.1
  # (vu), v_task with `pose` 11.8 -> 40.2 (vu), seed 0 (docs/results.md, session 26); 48 epochs
  # gain 2.8-4.7 points more but make the describer's process the pipeline's longer one (x1.09).
  # describer.history=input describer.epochs=8 describer.decay_epoch=6 describer.max_steps=4100
  # agent.plan_beams=1 is the describer before it
  history: decoder
  epochs: 40
  batch_size: 32
  lr: 0.001
  lr_final: 0.0001
  decay_epoch: 30
  d_model: 128
  n_layers: 2
  n_heads: 4
  d_ff: 256
  max_new_tokens: 32
  max_steps: 2680
  # not the paper's float32: bfloat16 where the CPU computes it natively (else float32), so that
  # the describer's process is no longer the pipeline's longer one; its exact match stays within
  # the spread over seeds, and no other stage changes (docs/results.md, session 24)
  precision: auto
agent:
  # not the paper's greedy decoding: the plan written at the start is the best of a beam search
  # over whole plans (4 beams), which only the decoder describer writes. v_task with `pose`
  # 39.1 -> 41.6 (vu), 30.5 -> 30.9 (vs), seeds 0-2 (docs/results.md, session 27);
  # agent.plan_beams=1 is the greedy plan
  plan_beams: 4
  # not the paper's agent (session 31; docs/beyond.md, "A Go to that ends where the next step
  # can act" and "Another place when the next step cannot act"): a Go to the skills walk ends
  # where the observation shows in reach what the next planned step acts on (the separator
  # does not end it before), an interaction acts on a class it applies to and the instruction
  # names, and a Go to that ends with the next step's object out of reach is followed by up
  # to 2 other places the describer writes. v_task without a navigator 2.8 -> 8.7 (vu),
  # 3.3 -> 6.6 (vs), with `pose` 41.6 -> 43.5 (vu), 30.9 -> 34.3 (vs), seeds 0-2
  # (docs/results.md, sessions 30 and 31).
  # agent.arrival=separator agent.arguments_afford=false agent.arguments_named=false
  # agent.replan_unreached=0 is the agent before it
  arrival: in_reach_only
  arguments_afford: true
  arguments_named: true
  replan_unreached: 2
# the baselines' own sections: their policy is optimised as the skill decoder is, their
# labeler is a T5 sized and optimised as the describer is (what the paper's comparison needs)
policy:
  epochs: 8
  batch_size: 16
  lr: 0.001
  lr_final: 0.0001
  decay_epoch: 6
labeler:
  epochs: 8
  batch_size: 32
  lr: 0.001
  lr_final: 0.0001
  decay_epoch: 6
  d_model: 128
  n_layers: 2
  n_heads: 4
  d_ff: 256
  max_new_tokens: 32
  max_steps: 4100
  precision: auto  # as the describer
trainer:
  checkpoint_every: 500
  parallel_describer: true  # the describer trains in a second process (2+ cores)
  # the separator and the skill VAE train in the paper's float32 (in bfloat16 they cost offline
  # v_exact 0.4-2.3 points: results.md, sessions 23 and 25); trainer.precision=auto trains every
  # stage in bfloat16 where the CPU has it
  precision: fp32
  log_every: 50
