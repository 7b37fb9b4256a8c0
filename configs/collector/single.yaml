# TorchRL's Collector in this process; num_envs > 1 batches envs in a SerialEnv.
kind: single
num_envs: 1
