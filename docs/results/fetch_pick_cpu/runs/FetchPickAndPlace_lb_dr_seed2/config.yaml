env:
  name: FetchPickAndPlace-v4
algo:
  name: ddpg
method:
  name: lb_dr
seed: 2
