# @package _global_
# CrossQ on MountainCarContinuous-v0 with the RL Zoo's settings (rl-baselines3-zoo hyperparams/crossq.yml, on top of
# SB3-contrib's CrossQ defaults): gSDE exploration with SB3's expln std (log_std -1, a new noise matrix every 32
# steps of an episode, as SB3 draws one at each rollout start of train_freq 32), a learned entropy weight from 1.0,
# gamma 0.9999, lr 7e-4 with Adam's beta1 0.5, batch 256, buffer 50k, 32 updates every 32 frames after 100 random
# frames, the actor stepped every 2nd update, [64, 64], Batch Renormalization of momentum 0.01 and eps 1e-3 whose
# corrections start after 100k updates (so never within the 50k here: plain batch norm, as in SB3), and SB3's
# critic loss (MSE). One deviation: SB3's CrossQ actor is batch-renormalised too; TorchRL's CrossQ actor (its sota
# script, and this trainer) is a plain MLP.
# The reference: `PYTHONPATH=/tmp/sb3 python benchmarks/sb3_reference.py CrossQ:MountainCarContinuous-v0 <seed>`.
# `train.py experiment=mountaincar_continuous_crossq method=none,lb_dr seed=0,1,2 -m`
defaults:
  - override /env: mountaincar_continuous
  - override /algo: crossq

total_frames: 50000
checkpoint:
  every_frames: 10000  # saving leaves training unchanged; resume=<run dir> continues a run
eval:
  every_frames: 5000
  episodes: 10

algo:
  exploration: gsde
  gsde_log_std_init: -1.0
  gsde_expln: true
  gsde_resample_every: 32
  fixed_alpha: false
  alpha_init: 1.0
  gamma: 0.9999
  lr: 7.0e-4
  adam_beta1: 0.5
  policy_delay: 2
  batch_size: 256
  buffer_size: 50000
  frames_per_batch: 32
  updates_per_batch: 32
  init_random_frames: 100
  hidden: [64, 64]
  loss_function: l2
  batch_renorm_momentum: 0.01
  batch_renorm_eps: 1.0e-3
  batch_renorm_warmup: 100000
