env:
  name: MountainCarContinuous-v0
algo:
  name: sac
method:
  name: nstep_lb_dr
seed: 4
