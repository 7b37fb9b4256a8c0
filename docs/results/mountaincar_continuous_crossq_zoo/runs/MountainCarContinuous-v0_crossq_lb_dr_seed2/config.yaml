env:
  name: MountainCarContinuous-v0
algo:
  name: crossq
method:
  name: lb_dr
seed: 2
