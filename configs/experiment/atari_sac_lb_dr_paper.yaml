# @package _global_
# The paper's discrete SAC + lb-DR on Atari: atari_sac_paper with 8 updates of 250 and no reward clipping.
defaults:
  - atari_sac_paper
  - override /method: lb_dr
  - _self_

env:
  clip_rewards: false
algo:
  batch_size: 250
  updates_per_batch: 8
