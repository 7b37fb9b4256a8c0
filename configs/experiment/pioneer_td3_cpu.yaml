# @package _global_
# pioneer_td3_paper scaled to a 2-core CPU: 2 worker processes x 1 env, 100 frames and 20 updates of 256 per
# iteration, a 300k buffer: `train.py -m experiment=pioneer_td3_cpu env=pioneer_push method=her,lb_dr_gd num_threads=1`.
defaults:
  - pioneer_td3_paper
  - _self_

total_frames: 100000
eval:
  every_frames: 5000
  episodes: 20
checkpoint:
  every_frames: 50000

collector:
  num_workers: 2
  num_envs: 1

algo:
  hidden: [256, 256]
  batch_size: 256
  buffer_size: 300000
  frames_per_batch: 100
  updates_per_batch: 20
