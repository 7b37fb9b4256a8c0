# @package _global_
# The paper's Fetch settings scaled to a 2-core CPU at the HER reference's replay ratio on one worker (issue 15):
# 2 worker processes x 1 env, 100 frames and 40 updates of 256 per iteration (so one soft target update per
# iteration, every 40 updates), a 1M buffer, [256, 256], Adam eps 1e-7, otherwise as fetch_ddpg_paper (gamma 0.98,
# 30% random actions, action L2 0.05, running observation normalisation). About 80 frames/s per run, two runs at a
# time with num_threads=1: `train.py experiment=fetch_ddpg_cpu env=fetch_push method=her num_threads=1` (docs/results.md).
# FetchReach learns in a few thousand frames: `train.py experiment=fetch_ddpg_cpu env=fetch_reach total_frames=10000`.
defaults:
  - fetch_ddpg_paper
  - _self_

total_frames: 600000
eval:
  every_frames: 25000
  episodes: 50
checkpoint:
  every_frames: 50000

collector:
  num_workers: 2
  num_envs: 1

algo:
  hidden: [256, 256]
  batch_size: 256
  buffer_size: 1000000
  adam_eps: 1.0e-7
  frames_per_batch: 100
  updates_per_batch: 40
