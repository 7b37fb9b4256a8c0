env:
  name: MountainCarContinuous-v0
algo:
  name: sac
method:
  name: lb_dr
seed: 0
