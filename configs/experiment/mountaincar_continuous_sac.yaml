# @package _global_
# SAC on MountainCarContinuous-v0 with the RL Zoo's settings (rl-baselines3-zoo hyperparams/sac.yml; its SAC
# reaches 94.7 after 50k steps): gSDE exploration (log_std -3.67, a new noise matrix every 32 steps of an
# episode; SB3 draws one at each rollout start of train_freq 32), a fixed entropy weight 0.1, gamma 0.9999,
# tau 0.01, lr 3e-4, batch 512, buffer 50k, 32 updates every 32 frames, learning from the first frames, [64, 64],
# and SB3's critic loss (MSE).
# `train.py experiment=mountaincar_continuous_sac method=none,lb_dr,nstep_lb_dr seed=0,1,2,3,4 -m`
defaults:
  - override /env: mountaincar_continuous
  - override /algo: sac

total_frames: 50000
checkpoint:
  every_frames: 10000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 5000
  episodes: 10

algo:
  exploration: gsde
  gsde_log_std_init: -3.67
  gsde_resample_every: 32
  fixed_alpha: true
  alpha_init: 0.1
  gamma: 0.9999
  tau: 0.01
  lr: 3.0e-4
  batch_size: 512
  buffer_size: 50000
  frames_per_batch: 32
  updates_per_batch: 32
  init_random_frames: 0
  hidden: [64, 64]
  loss_function: l2
