name: sac
gamma: 0.99
lr: 1.0e-3
adam_eps: 1.0e-7
hidden: [64, 64]
batch_size: 128
buffer_size: 100000
frames_per_batch: 100
init_random_frames: 1000
updates_per_batch: 25
max_grad_norm: null  # clip the gradient's global norm before each step (SB3's DQN: 10); null: no clipping
tau: 0.05
alpha_init: 1.0
fixed_alpha: false
obs_norm: false
obs_norm_clip: 5.0
target_update_every: 1
