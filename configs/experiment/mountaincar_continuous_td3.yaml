# @package _global_
# TD3 (DDPG + two critics, as in the paper) with wide exploration noise, under which the baseline solves
# MountainCarContinuous-v0 in about 30k frames (two CPU minutes):
# `train.py experiment=mountaincar_continuous_td3 method=none,lb_dr -m`.
defaults:
  - override /env: mountaincar_continuous
  - override /algo: td3

total_frames: 40000
eval:
  every_frames: 5000

algo:
  init_random_frames: 5000
  sigma_init: 1.0
  sigma_end: 0.3
  sigma_anneal_frames: 40000
