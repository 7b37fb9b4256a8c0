env:
  name: FetchPickAndPlace-v4
algo:
  name: ddpg
method:
  name: her
seed: 2
