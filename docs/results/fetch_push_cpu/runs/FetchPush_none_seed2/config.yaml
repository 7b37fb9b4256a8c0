env:
  name: FetchPush-v4
algo:
  name: ddpg
method:
  name: none
seed: 2
