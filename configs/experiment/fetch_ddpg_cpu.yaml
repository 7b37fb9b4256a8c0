# @package _global_
# The paper's Fetch settings scaled to a 2-core CPU: 2 worker processes x 1 env, 100 frames and 10 updates of
# 256 per iteration, otherwise as fetch_ddpg_paper (gamma 0.98, 30% random actions, action L2 0.05, running
# observation normalisation, soft target updates every 40 updates). FetchReach learns in a few minutes:
# `train.py experiment=fetch_ddpg_cpu env=fetch_reach method=her,lb_gd -m num_threads=1`.
defaults:
  - fetch_ddpg_paper
  - _self_

total_frames: 20000
eval:
  every_frames: 2000
  episodes: 20
checkpoint:
  every_frames: 10000

collector:
  num_workers: 2
  num_envs: 1

algo:
  hidden: [256, 256]
  batch_size: 256
  buffer_size: 200000
  frames_per_batch: 100
  updates_per_batch: 10
