# @package _global_
# Discrete SAC (the paper's Atari algorithm) on MinAtar, on MinAtar's reference network and DQN schedule: one 3x3
# conv of 16 filters and 128 hidden units for each critic and the actor, batch 32, a 100k buffer, replay from
# 5,000 frames, one update per frame (in bursts of 32), gamma 0.99. The optimiser and the SAC terms are the paper's
# Atari SAC's (Adam 5e-4, soft target updates tau 0.05 every 20 updates, the target entropy of 0.9 on one action
# and 0.1 spread over the others). First settings, not yet tuned against a published anchor.
# `train.py experiment=minatar_discrete_sac env=minatar_breakout method=none,lb_dr seed=0,1,2 -m`
defaults:
  - override /env: minatar_breakout
  - override /algo: discrete_sac
  - _self_

total_frames: 1000000
eval:
  every_frames: 50000
  episodes: 10
  max_steps: 10000
checkpoint:
  every_frames: 100000  # saving leaves training unchanged; resume=<run dir> continues a run

algo:
  network: minatar_cnn
  cnn_hidden: 128
  lr: 5.0e-4
  adam_eps: 1.0e-8
  gamma: 0.99
  batch_size: 32
  buffer_size: 100000
  frames_per_batch: 32
  updates_per_batch: 32
  init_random_frames: 5000
  tau: 0.05
  target_update_every: 20
  target_entropy_spread: 0.1
