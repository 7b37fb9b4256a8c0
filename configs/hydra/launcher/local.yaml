# Runs a sweep's jobs in parallel on this machine with Hydra's joblib launcher (`pip install -e ".[sweeps]"`):
# `train.py -m hydra/launcher=local method=none,lb_dr seed=0,1 num_threads=1`. One job per core; give each job
# one torch thread (num_threads=1), or the jobs fight over the cores (about 10x slower on 2 cores).
defaults:
  - joblib

n_jobs: 2
