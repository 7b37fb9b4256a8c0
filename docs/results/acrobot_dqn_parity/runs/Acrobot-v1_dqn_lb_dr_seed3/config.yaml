env:
  name: Acrobot-v1
algo:
  name: dqn
method:
  name: lb_dr
seed: 3
