env:
  name: MountainCarContinuous-v0
algo:
  name: crossq
method:
  name: none
seed: 2
