# HER + the goal-distance bound on relabelled transitions: f = -(1 - gamma^d) / (1 - gamma).
name: lb_gd
her_ratio: 0.8
alpha: 1.0
tight: false  # true: use the first step k <= d at which the stored trajectory already reaches the new goal
