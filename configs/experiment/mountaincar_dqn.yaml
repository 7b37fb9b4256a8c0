# @package _global_
# DQN settings under which the baseline solves MountainCar-v0 in about 40k frames (a few CPU minutes),
# after the tuned RL-Zoo settings: `train.py experiment=mountaincar_dqn method=none,lb_dr -m`.
defaults:
  - override /env: mountaincar
  - override /algo: dqn

total_frames: 120000
eval:
  every_frames: 8000

algo:
  lr: 4.0e-3
  gamma: 0.98
  hidden: [256, 256]
  buffer_size: 10000
  frames_per_batch: 16
  updates_per_batch: 8
  init_random_frames: 1000
  target_update_interval: 300
  eps_anneal_frames: 24000
  eps_end: 0.07
