env:
  name: FetchPickAndPlace-v4
algo:
  name: ddpg
method:
  name: none
seed: 2
