name: ddpg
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
sigma_init: 0.5
sigma_end: 0.1
sigma_anneal_frames: 20000
random_eps: 0.0  # share of uniformly random actions while collecting (HER's DDPG: 0.3)
action_l2: 0.0  # actor penalty weight on mean(a^2) (HER's DDPG: 0.05)
obs_norm: false  # normalise observation (and goal) with running statistics, clipped to +-obs_norm_clip
obs_norm_clip: 5.0
target_update_every: 1  # soft target update every this many gradient updates (HER's DDPG: 40)
