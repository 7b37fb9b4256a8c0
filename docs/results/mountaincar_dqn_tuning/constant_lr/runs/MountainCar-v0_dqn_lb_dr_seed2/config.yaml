env:
  name: MountainCar-v0
algo:
  name: dqn
method:
  name: lb_dr
seed: 2
