# Submits each job of a sweep to Slurm with Hydra's submitit launcher (`pip install -e ".[slurm]"`):
# `train.py -m hydra/launcher=slurm hydra.launcher.partition=<yours> experiment=fetch_ddpg_paper
#  env=fetch_push,fetch_slide method=her,lb_gd,lb_dr_gd seed=0,1,2`. Sized for the paper's Fetch runs
# (38 envs in worker processes); override what your cluster needs (account, qos, gpus_per_node, ...).
defaults:
  - submitit_slurm

timeout_min: 2880
cpus_per_task: 40
mem_gb: 64
nodes: 1
tasks_per_node: 1
partition: null
