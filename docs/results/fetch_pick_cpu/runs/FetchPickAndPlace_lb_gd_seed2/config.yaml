env:
  name: FetchPickAndPlace-v4
algo:
  name: ddpg
method:
  name: lb_gd
seed: 2
