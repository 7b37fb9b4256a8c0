# TD(lambda) targets (TorchRL's TDLambdaEstimator) on sampled sub-trajectories of slice_len transitions
# (SliceSampler); each row looks ahead to the end of its slice. The paper's best: 3 steps, lambda 0.95 (A.5.1).
name: td_lambda
slice_len: 3
lmbda: 0.95
