# @package _global_
# The paper's Pioneer settings (REFERENCE section 5): TD3 as the paper uses it (DDPG with two critics and a min
# target, no target-policy noise), HER at 50%, 30 envs x 100 steps per iteration in worker processes, 40
# updates of 5000, soft target update (tau 0.05) every 40 updates, gamma 0.99, no observation normalisation,
# 6M-transition buffer, 5M frames for Push (use total_frames=14000000 for PushReach), evaluation every 200
# iterations over 100 episodes, and the squared TD error of Eq. 3 (TorchRL's TD3Loss defaults to Huber, which caps each
# sample's gradient where a bound lifts a target by tens). No action penalty: the paper's "mostly the same as in
# FetchEnv" may include Fetch's 0.05, but the CPU run that learned Push had none (docs/results.md).
# `train.py experiment=pioneer_td3_paper env=pioneer_push method=lb_dr_gd`.
defaults:
  - override /env: pioneer_push
  - override /algo: td3
  - override /method: her
  - override /collector: multi_sync

total_frames: 5000000
eval:
  every_frames: 600000
  episodes: 100
  max_steps: 200
checkpoint:
  every_frames: 500000

collector:
  num_workers: 15
  num_envs: 2

method:
  her_ratio: 0.5

algo:
  gamma: 0.99
  lr: 1.0e-3
  adam_eps: 1.0e-8
  hidden: [256, 256, 256]
  batch_size: 5000
  buffer_size: 6000000
  frames_per_batch: 3000
  init_random_frames: 0
  updates_per_batch: 40
  tau: 0.05
  target_update_every: 40
  policy_noise: 0.0
  sigma_init: 0.2
  sigma_end: 0.2
  random_eps: 0.3
  loss_function: l2
  obs_norm: false
