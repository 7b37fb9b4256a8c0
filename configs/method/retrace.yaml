# Retrace (Munos et al., 2016) on sampled sub-trajectories: traces c = lmbda * min(1, pi/mu), mu stored at
# collection. For dqn, dqn's greedy target policy makes c = lmbda on greedy actions, 0 otherwise; sac and
# discrete_sac store their log mu. Not for ddpg/td3 (a deterministic actor's density is 0 at a stored action).
name: retrace
slice_len: 3
lmbda: 0.95
