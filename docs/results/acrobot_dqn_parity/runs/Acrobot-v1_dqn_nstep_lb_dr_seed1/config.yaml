env:
  name: Acrobot-v1
algo:
  name: dqn
method:
  name: nstep_lb_dr
seed: 1
