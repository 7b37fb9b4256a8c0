# n-step targets lower bounded by the stored discounted return (lb-DR on top of MultiStepTransform).
name: nstep_lb_dr
n_steps: 3
alpha: 1.0
reward_floor: ${oc.select:env.reward_floor,null}
allow_stochastic: false
