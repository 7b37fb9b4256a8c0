kind: wandb
experiment: torchrl-lb
kwargs:
  project: torchrl-lb
  offline: true
