# @package _global_
# DQN on MinAtar with the settings of MinAtar's reference DQN (examples/dqn.py of kenjyoung/MinAtar): one 3x3 conv
# of 16 filters and 128 hidden units, batch 32, a 100k buffer, replay from 5,000 frames, one update per frame, a
# target copy every 1,000 updates, epsilon from 1 to 0.1, gamma 0.99, Huber loss, centred RMSprop (lr 2.5e-4,
# alpha 0.95, eps 0.01, momentum 0.95), no double Q and no gradient clipping.
# Deviations, each because of how this trainer runs: updates come in bursts of 32 after every 32 frames (the same
# one update per frame; data and the acting policy at most 31 frames staler), and epsilon anneals from frame 0
# over the first 105k frames (the reference: over the 100k frames after replay starts; both reach 0.1 at 105k).
# Sticky actions are off (env.make_kwargs.sticky_action_prob=0; the reference's 0.1 makes every game stochastic).
# `train.py experiment=minatar_dqn env=minatar_breakout method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: minatar_breakout
  - override /algo: dqn
  - _self_

total_frames: 1000000
eval:
  every_frames: 50000
  episodes: 10
  max_steps: 10000
checkpoint:
  every_frames: 100000  # saving leaves training unchanged; resume=<run dir> continues a run

algo:
  network: minatar_cnn
  cnn_hidden: 128
  optimizer: rmsprop
  lr: 2.5e-4
  rmsprop_alpha: 0.95
  rmsprop_eps: 0.01
  rmsprop_momentum: 0.95
  rmsprop_centered: true
  gamma: 0.99
  batch_size: 32
  buffer_size: 100000
  frames_per_batch: 32
  updates_per_batch: 32
  init_random_frames: 5000
  double_dqn: false
  loss_function: smooth_l1
  max_grad_norm: null
  target_update_interval: 1000
  eps_init: 1.0
  eps_end: 0.1
  eps_anneal_frames: 105000
