env:
  name: MountainCarContinuous-v0
algo:
  name: td3
method:
  name: none
seed: 1
