# @package _global_
# Double DQN on Atari as a second baseline, on the same pipeline and schedule as atari_sac_paper (Nature-DQN
# torso, Adam 5e-4, 1M buffer on disk, epsilon annealed from 1 to 0.01 over the first 1M frames, hard target
# copy every 2000 updates). `method=lb_dr` adds the return bound.
defaults:
  - atari_paper_pipeline
  - override /algo: dqn
  - _self_

algo:
  gamma: 0.99
  lr: 5.0e-4
  adam_eps: 1.0e-8
  batch_size: 500
  buffer_size: 1000000
  frames_per_batch: 240
  init_random_frames: 500
  updates_per_batch: 4
  double_dqn: true
  target_update_interval: 2000
  eps_init: 1.0
  eps_end: 0.01
  eps_anneal_frames: 1000000
