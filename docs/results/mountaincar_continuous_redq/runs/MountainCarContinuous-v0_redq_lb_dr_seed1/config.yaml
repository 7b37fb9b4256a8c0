env:
  name: MountainCarContinuous-v0
algo:
  name: redq
method:
  name: lb_dr
seed: 1
