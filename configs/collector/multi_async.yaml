# TorchRL's MultiAsyncCollector: num_workers processes, each stepping num_envs envs, each worker's batch handed
# over as soon as it is ready (batches from different workers interleave; episodes are followed by traj ids).
# Not bit-reproducible: which worker delivers first depends on timing.
kind: multi_async
num_workers: 2
num_envs: 1
