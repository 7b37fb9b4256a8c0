# One run: `python sota-implementations/train.py env=mountaincar algo=dqn method=lb_dr seed=3`.
# A sweep: `python sota-implementations/train.py -m method=none,lb_dr seed=0,1,2`.
# Every key and its default is declared in torchrl_lb/trainer/config.py (algo, collector, logger and the root)
# and torchrl_lb/trainer/methods/ (method); `--cfg job` prints the composed config. The files here name tasks
# (env/) and bundles of settings (experiment/).
defaults:
  - base_config
  - env: cartpole
  - algo: dqn
  - method: none
  - logger: csv
  - collector: single
  - _self_
  - experiment: null  # a named bundle of settings that overrides the above, e.g. experiment=mountaincar_dqn

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d_%H-%M-%S}_${env.name}_${algo.name}_${method.name}_seed${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${env.name}_${algo.name}_${method.name}_seed${seed}
