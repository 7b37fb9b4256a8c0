kind: tensorboard
experiment: logs
