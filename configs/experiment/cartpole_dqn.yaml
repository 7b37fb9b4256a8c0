# @package _global_
# DQN on CartPole-v1 at the RL Zoo's strength: its tuned hyper-parameters (rl-baselines3-zoo hyperparams/dqn.yml,
# the version its benchmark table was made with: 500.0 +- 0.0 after 50k steps) and SB3's DQN update rule
# (Huber loss, gradient norm clipped at 10, no double Q, Adam's default eps).
# SB3 counts target_update_interval (10) in env steps and trains in bursts of 128 updates every 256 steps, so
# its target is the online network at the start of each burst: here, a copy every 128 updates.
# `train.py experiment=cartpole_dqn method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: cartpole
  - override /algo: dqn

total_frames: 50000
checkpoint:
  every_frames: 10000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 2560
  episodes: 10

algo:
  gamma: 0.99
  lr: 2.3e-3
  adam_eps: 1.0e-8
  hidden: [256, 256]
  batch_size: 64
  buffer_size: 100000
  frames_per_batch: 256
  updates_per_batch: 128
  init_random_frames: 1000
  double_dqn: false
  loss_function: smooth_l1
  max_grad_norm: 10.0
  target_update_interval: 128
  eps_init: 1.0
  eps_end: 0.04
  eps_anneal_frames: 8000  # exploration_fraction 0.16 of 50k steps
