# Runs each job of a sweep as a Ray task (Hydra's Ray launcher, `pip install hydra-ray-launcher==1.2.2`; it pins
# cloudpickle 2.2.1, which the joblib launcher's joblib 1.6 refuses, so install it in its own environment):
# `train.py -m hydra/launcher=ray_cluster hydra.launcher.ray.init.address=<head:port> experiment=... seed=0,1,2`.
# With address null it starts Ray on this machine. Each job asks Ray for remote.num_cpus cores.
# Written out in full (the plugin's `ray` schema has exactly these fields), so it composes without the plugin.
_target_: hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher
ray:
  init:
    address: null
  remote:
    num_cpus: 1
