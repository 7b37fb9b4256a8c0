# @package _global_
# What the paper's Atari runs share (Appendix A.3), whatever the algorithm: 30 envs x 8 steps per iteration in
# worker processes, a 1M-transition buffer on disk, evaluation every 1000 iterations over 100 full games with
# 5% random actions, 12M steps (Atlantis: 6M). The algorithms' own settings: atari_sac_paper, atari_dqn_paper.
defaults:
  - override /env: atari_breakout
  - override /method: none
  - override /collector: multi_sync

total_frames: 12000000
eval:
  every_frames: 240000  # 1000 iterations
  episodes: 100
  max_steps: 27000  # 108k frames: ALE's cap
  policy: epsilon
  epsilon: 0.05
checkpoint:
  every_frames: 1000000
buffer:
  storage: memmap

collector:
  num_workers: 15
  num_envs: 2
