env:
  name: MountainCarContinuous-v0
algo:
  name: redq
method:
  name: none
seed: 2
