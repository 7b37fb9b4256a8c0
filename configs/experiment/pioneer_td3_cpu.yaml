# @package _global_
# pioneer_td3_paper scaled to a 2-core CPU as fetch_ddpg_cpu scales the Fetch settings (issue 15): the HER reference's
# replay ratio on one worker, i.e. 2 worker processes x 1 env, 100 frames and 40 updates of 256 per iteration (one
# soft target update per iteration, every 40 updates), a 1M buffer, Adam eps 1e-7, [256, 256]; otherwise as
# pioneer_td3_paper (TD3 without target-policy noise, HER 50%, gamma 0.99, 30% random actions, MSE). With these
# settings HER reaches 0.36 eval success on Push at 600k frames (seed 0; docs/results.md). About 80 frames/s per run,
# two runs at a time with num_threads=1, so 600k frames take about 2.2 h:
# `train.py experiment=pioneer_td3_cpu env=pioneer_push method=her num_threads=1` (docs/results.md).
defaults:
  - pioneer_td3_paper
  - _self_

total_frames: 600000
eval:
  every_frames: 25000
  episodes: 50
checkpoint:
  every_frames: 100000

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
