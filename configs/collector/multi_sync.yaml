# TorchRL's MultiSyncCollector: num_workers processes, each stepping num_envs envs.
kind: multi_sync
num_workers: 2
num_envs: 1
