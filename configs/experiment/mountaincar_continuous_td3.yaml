# @package _global_
# TD3 (DDPG + two critics, as in the paper) with wide exploration noise, under which the baseline solves
# MountainCarContinuous-v0 well inside the RL Zoo's budget (its TD3: 93.5 +- 0.1 after 300k steps; here 50k
# frames, a few CPU minutes). The RL Zoo gets its exploration from Ornstein-Uhlenbeck noise of std 0.5; here
# Gaussian noise of std 1.0 annealed to 0.3 over 40k frames, after 5k uniformly random frames, does it.
# `train.py experiment=mountaincar_continuous_td3 method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: mountaincar_continuous
  - override /algo: td3

total_frames: 50000
checkpoint:
  every_frames: 0  # a checkpoint resets the envs, cutting episodes: none in a parity run
eval:
  every_frames: 5000
  episodes: 10

algo:
  init_random_frames: 5000
  sigma_init: 1.0
  sigma_end: 0.3
  sigma_anneal_frames: 40000
