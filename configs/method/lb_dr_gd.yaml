# HER + both bounds: the return-to-go on transitions that keep their goal, the goal-distance bound on
# relabelled ones (the stored return belongs to the original goal).
name: lb_dr_gd
her_ratio: 0.8
alpha: 1.0
tight: false
reward_floor: null
allow_stochastic: false
