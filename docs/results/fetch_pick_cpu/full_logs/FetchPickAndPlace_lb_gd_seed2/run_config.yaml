env:
  name: FetchPickAndPlace-v4
  kind: gym
  gym_module: gymnasium_robotics
  make_kwargs: {}
  max_episode_steps: null
  reward_threshold: null
  reward_floor: null
  goal_env: true
  episodic: true
  info_keys:
  - is_success
  stochastic: false
  terminated_key: null
  frame_skip: 4
  clip_rewards: false
  repeat_action_probability: null
algo:
  name: ddpg
  gamma: 0.98
  lr: 0.001
  lr_end: null
  adam_eps: 1.0e-07
  adam_beta1: 0.9
  hidden:
  - 256
  - 256
  batch_size: 256
  buffer_size: 1000000
  frames_per_batch: 100
  init_random_frames: 0
  updates_per_batch: 40
  loss_function: l2
  max_grad_norm: null
  target_range: null
  target_update_every: 40
  policy_delay: 1
  obs_norm: true
  obs_norm_clip: 5.0
  cnn_hidden: 512
  tau: 0.05
  noise: gaussian
  sigma_init: 0.2
  sigma_end: 0.2
  sigma_anneal_frames: 20000
  random_eps: 0.3
  action_l2: 0.05
method:
  name: lb_gd
  her_ratio: 0.8
  alpha: 1.0
  tight: false
collector:
  kind: multi_sync
  num_envs: 1
  num_workers: 2
  sync: false
  ray_init: {}
logger:
  kind: csv
  experiment: logs
  tracking_uri: null
  kwargs: {}
buffer:
  storage: tensor
  scratch_dir: null
checkpoint:
  every_frames: 50000
  keep: 2
eval:
  every_frames: 25000
  episodes: 50
  max_steps: 50
  policy: deterministic
  epsilon: 0.05
seed: 2
total_frames: 600000
progress_bar: false
num_threads: 1
resume: null
run_dir: ${hydra:runtime.output_dir}
