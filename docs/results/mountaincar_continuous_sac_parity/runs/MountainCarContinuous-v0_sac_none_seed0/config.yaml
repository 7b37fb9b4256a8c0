env:
  name: MountainCarContinuous-v0
algo:
  name: sac
method:
  name: none
seed: 0
