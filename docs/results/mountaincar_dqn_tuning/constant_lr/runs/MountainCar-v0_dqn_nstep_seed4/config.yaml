env:
  name: MountainCar-v0
algo:
  name: dqn
method:
  name: nstep
seed: 4
