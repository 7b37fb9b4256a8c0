name: dqn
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
double_dqn: true
loss_function: l2  # TD error loss: l2 (TorchRL's default), smooth_l1 (Huber, as SB3's DQN) or l1
target_update_interval: 250  # updates between hard target copies
eps_init: 1.0
eps_end: 0.05
eps_anneal_frames: 10000
cnn_hidden: 512  # width of the Nature-DQN torso's last layer, on pixel envs
