env:
  name: MountainCar-v0
algo:
  name: dqn
method:
  name: none
seed: 1
