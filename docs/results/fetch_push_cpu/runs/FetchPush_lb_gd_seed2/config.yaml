env:
  name: FetchPush-v4
algo:
  name: ddpg
method:
  name: lb_gd
seed: 2
