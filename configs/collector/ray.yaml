# TorchRL's RayCollector: num_workers remote collectors (Ray actors, on this machine or a Ray cluster), each
# stepping num_envs envs; trajectory ids are made unique across workers (torchrl_lb.collectors.UniqueTrajIds),
# which the bound-making transforms need. `pip install -e ".[ray]"`; ray_init goes to ray.init (e.g. address).
kind: ray
num_workers: 2
num_envs: 1
sync: false
ray_init:
  include_dashboard: false
  log_to_driver: false
