# Optimality tightening (He et al., 2016): the TD loss plus coef * (relu(L - Q)^2 + relu(Q - U)^2), with L and U
# the bootstrapped lower and upper bounds from the 2- to (n_steps + 1)-step returns after and before each row
# (their k = 1..K), on sub-trajectories of slice_len = 2 n_steps + 3. Their K = 4 and penalty 4 (paper, A.5.2).
name: opt_tight
n_steps: 4
slice_len: 11
coef: 4.0
