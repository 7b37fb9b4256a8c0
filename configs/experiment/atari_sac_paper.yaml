# @package _global_
# The paper's discrete SAC on Atari (Appendix A.3): 30 envs x 8 steps per iteration in worker processes,
# 4 updates of 500, target update every 20 updates with tau 0.05, gamma 0.99, Adam lr 5e-4, 1M-transition
# buffer on disk, 500 steps before training, target entropy of 0.1 probability spread over all but one action,
# evaluation every 1000 iterations over 100 full games with 5% random actions, 12M steps (Atlantis: 6M).
# For lb-DR the paper uses 8 updates of 250 and no reward clipping: experiment=atari_sac_lb_dr_paper.
# `train.py experiment=atari_sac_paper env=atari_qbert seed=0`
defaults:
  - atari_paper_pipeline
  - override /algo: discrete_sac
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
  tau: 0.05
  target_update_every: 20
  target_entropy_spread: 0.1
