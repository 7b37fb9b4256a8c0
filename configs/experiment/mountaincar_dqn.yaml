# @package _global_
# DQN on MountainCar-v0 at the RL Zoo's strength (-100.8 +- 9.9 after 120k steps): its tuned hyper-parameters
# (rl-baselines3-zoo hyperparams/dqn.yml, the version of its benchmark table) and SB3's DQN update rule (Huber
# loss, gradient norm clipped at 10, no double Q, Adam's default eps). train_freq 16 with gradient_steps 8:
# 8 updates every 16 steps; the target (600 env steps) is copied every 300 updates. One addition to the zoo's
# settings: the learning rate annealed linearly to 0 over the run (SB3's linear schedule, `lin_4e-3` in the zoo's
# notation). With the zoo's constant rate the greedy policy swings by 20-50 between late evaluations and 2 of 5
# seeds ended at -132 (BENCHMARKS.md, "MountainCar-v0").
# `train.py experiment=mountaincar_dqn method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: mountaincar
  - override /algo: dqn

total_frames: 120000
checkpoint:
  every_frames: 20000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 8000
  episodes: 10

algo:
  gamma: 0.98
  lr: 4.0e-3
  lr_end: 0.0
  adam_eps: 1.0e-8
  hidden: [256, 256]
  batch_size: 128
  buffer_size: 10000
  frames_per_batch: 16
  updates_per_batch: 8
  init_random_frames: 1000
  double_dqn: false
  loss_function: smooth_l1
  max_grad_norm: 10.0
  target_update_interval: 300
  eps_init: 1.0
  eps_end: 0.07
  eps_anneal_frames: 24000  # exploration_fraction 0.2 of 120k steps
