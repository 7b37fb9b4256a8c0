# Optimality tightening (He et al., 2016): the TD loss plus coef * (relu(L - Q)^2 + relu(Q - U)^2), with L and U
# the bootstrapped n-step lower and upper bounds from the n_steps transitions after and before each row
# (sub-trajectories of slice_len = 2 n_steps + 1). Their n = 4 and penalty 4 (paper, Appendix A.5.2).
name: opt_tight
n_steps: 4
slice_len: 9
coef: 4.0
