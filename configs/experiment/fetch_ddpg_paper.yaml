# @package _global_
# The paper's Fetch settings (Appendix A.3; DDPG + HER as in Plappert et al. 2018): 38 envs x 50 steps per
# iteration in worker processes, 40 updates of 5000, soft target update (tau 0.05) every 40 updates,
# gamma 0.98, 30% random actions, action L2 penalty 0.05, observation normalisation clipped at 5, 3x256
# MLPs, Adam 1e-3, 2M-transition buffer, 2M frames. Pick the task and method:
# `train.py experiment=fetch_ddpg_paper env=fetch_push method=lb_dr_gd seed=0`. Needs about 40 cores.
defaults:
  - override /env: fetch_push
  - override /algo: ddpg
  - override /method: her
  - override /collector: multi_sync

total_frames: 2000000
eval:
  every_frames: 76000  # 40 iterations
  episodes: 200
  max_steps: 50
checkpoint:
  every_frames: 200000

collector:
  num_workers: 19
  num_envs: 2

algo:
  gamma: 0.98
  lr: 1.0e-3
  adam_eps: 1.0e-8
  hidden: [256, 256, 256]
  batch_size: 5000
  buffer_size: 2000000
  frames_per_batch: 1900
  init_random_frames: 0
  updates_per_batch: 40
  tau: 0.05
  target_update_every: 40
  sigma_init: 0.2
  sigma_end: 0.2
  random_eps: 0.3
  action_l2: 0.05
  obs_norm: true
  obs_norm_clip: 5.0
