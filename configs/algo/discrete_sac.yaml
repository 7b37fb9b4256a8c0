name: discrete_sac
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
target_entropy_weight: 0.2
target_entropy_spread: null  # e.g. 0.1: target entropy of 0.9 on one action, 0.1 spread over the others (paper)
target_update_every: 1  # soft target update every this many gradient updates
cnn_hidden: 512  # width of the Nature-DQN torso's last layer, on pixel envs
