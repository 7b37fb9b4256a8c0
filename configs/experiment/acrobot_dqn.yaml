# @package _global_
# DQN on Acrobot-v1 at the RL Zoo's strength (-76.6 +- 11.8 after 100k steps): its tuned hyper-parameters
# (rl-baselines3-zoo hyperparams/dqn.yml, the version of its benchmark table) and SB3's DQN update rule (Huber
# loss, gradient norm clipped at 10, no double Q). gradient_steps -1 with train_freq 4: 4 updates every 4 steps;
# the target (250 env steps) is copied every 250 updates.
# `train.py experiment=acrobot_dqn method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: acrobot
  - override /algo: dqn

total_frames: 100000
checkpoint:
  every_frames: 10000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 5000
  episodes: 10

algo:
  gamma: 0.99
  lr: 6.3e-4
  adam_eps: 1.0e-8
  hidden: [256, 256]
  batch_size: 128
  buffer_size: 50000
  frames_per_batch: 4
  updates_per_batch: 4
  init_random_frames: 128
  double_dqn: false
  loss_function: smooth_l1
  max_grad_norm: 10.0
  target_update_interval: 250
  eps_init: 1.0
  eps_end: 0.1
  eps_anneal_frames: 12000  # exploration_fraction 0.12 of 100k steps
