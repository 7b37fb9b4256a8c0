env:
  name: PioneerPush-v0
algo:
  name: td3
method:
  name: her
seed: 2
