# n-step transitions (TorchRL's MultiStepTransform in the buffer): y = sum_{k<n} gamma^k r_{t+k} + gamma^n Q'(s_{t+n}).
# Uncorrected off-policy: the stored actions after t were the behaviour policy's (paper, Appendix A.5.1).
name: nstep
n_steps: 3
