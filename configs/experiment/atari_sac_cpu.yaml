# @package _global_
# atari_sac_paper scaled to a 2-core CPU for a quick look: 2 worker processes x 2 envs x 8 steps, 4 updates of
# 64 per iteration, a 100k buffer in memory, evaluation over 2 games. Works with any atari_* env, any method:
# `train.py experiment=atari_sac_cpu env=atari_breakout method=none,lb_dr -m num_threads=1`.
defaults:
  - atari_sac_paper
  - _self_

total_frames: 50000
eval:
  every_frames: 10000
  episodes: 2
checkpoint:
  every_frames: 25000
buffer:
  storage: tensor

collector:
  num_workers: 2
  num_envs: 2

algo:
  batch_size: 64
  buffer_size: 100000
  frames_per_batch: 32
  updates_per_batch: 4
