# One run: `python sota-implementations/train.py env=mountaincar algo=dqn method=lb_dr seed=3`.
# A sweep: `python sota-implementations/train.py -m method=none,lb_dr seed=0,1,2`.
defaults:
  - env: cartpole
  - algo: dqn
  - method: none
  - logger: csv
  - collector: single
  - _self_
  - experiment: null  # a named bundle of settings that overrides the above, e.g. experiment=mountaincar_dqn

seed: 0
total_frames: 20000
progress_bar: true
# torch's intra-op threads (null: torch's default, all cores). Use 1 when several runs share the machine
# (a parallel sweep): two 2-thread runs on 2 cores train about 10x slower than two 1-thread runs.
num_threads: null
# Resume the run in this directory from its latest checkpoint (same config).
resume: null

buffer:
  storage: tensor  # tensor (in memory) or memmap (files under scratch_dir: Atari's 1M frames live on disk)
  scratch_dir: null  # memmap only; null: a temporary directory

checkpoint:
  # TorchRL checkpoints (torchrl.checkpoint) under <run dir>/checkpoints/frames-<n>/. Every checkpoint also
  # reseeds and resets the envs (cutting their episodes), so that a resumed run continues exactly like an
  # uninterrupted one. 0 disables checkpoints.
  every_frames: 10000
  # How many of the latest checkpoints are kept (an integer >= 1); may change on resume.
  keep: 2

eval:
  every_frames: 2000
  episodes: 5
  max_steps: 1000
  policy: deterministic  # or epsilon: `epsilon` of the actions random
  epsilon: 0.05

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d_%H-%M-%S}_${env.name}_${algo.name}_${method.name}_seed${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${env.name}_${algo.name}_${method.name}_seed${seed}
