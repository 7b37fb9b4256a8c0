# @package _global_
# TD3 (DDPG + two critics, as in the paper) on MountainCarContinuous-v0 with the RL Zoo's exploration:
# Ornstein-Uhlenbeck action noise of sigma 0.5 (its TD3 reaches 93.5 +- 0.1 after 300k steps; this budget is 100k
# frames). Independent Gaussian noise (even of std 1.0) leaves most seeds without a single success to learn from:
# the car needs many pushes the same way in a row.
# `train.py experiment=mountaincar_continuous_td3 method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: mountaincar_continuous
  - override /algo: td3

total_frames: 100000
checkpoint:
  every_frames: 20000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 10000
  episodes: 10

algo:
  init_random_frames: 5000
  noise: ou
  sigma_init: 0.5
  sigma_end: 0.5
  sigma_anneal_frames: 40000
