env:
  name: MountainCar-v0
algo:
  name: dqn
method:
  name: nstep_lb_dr
seed: 4
