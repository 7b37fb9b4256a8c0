# TorchRL's WandbLogger. Offline by default (no account needed; `wandb sync <run dir>/wandb/offline-run-*`
# uploads later); set logger.kwargs.wandb_kwargs.offline=false to stream to the W&B service.
kind: wandb
experiment: torchrl-lb
kwargs:
  wandb_kwargs:
    project: torchrl-lb
    offline: true
