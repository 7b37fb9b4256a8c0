# @package _global_
# The SAC family (sac, redq, crossq) on MountainCarContinuous-v0 with the schedule of mountaincar_continuous_td3:
# 5k uniformly random frames, then 25 updates of 128 per 100 frames; exploration is the policy's own entropy.
# `train.py experiment=mountaincar_continuous_sac_family algo=crossq,redq method=none,lb_dr seed=0,1,2 -m`
defaults:
  - override /env: mountaincar_continuous
  - override /algo: crossq

total_frames: 50000
checkpoint:
  every_frames: 10000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 5000
  episodes: 10

algo:
  init_random_frames: 5000
