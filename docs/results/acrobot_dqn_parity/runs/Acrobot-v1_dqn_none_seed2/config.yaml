env:
  name: Acrobot-v1
algo:
  name: dqn
method:
  name: none
seed: 2
