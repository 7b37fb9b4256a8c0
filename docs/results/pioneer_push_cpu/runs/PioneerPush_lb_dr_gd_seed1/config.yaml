env:
  name: PioneerPush-v0
algo:
  name: td3
method:
  name: lb_dr_gd
seed: 1
