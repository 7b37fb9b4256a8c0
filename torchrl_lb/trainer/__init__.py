"""The parts of the off-policy trainer of ``sota-implementations/train.py``, assembled from TorchRL: its config
schema (:mod:`~torchrl_lb.trainer.config`), algorithms, methods, envs, networks, evaluation, checkpoints and
checks. The training loop itself is the script's ``main()``, to be read top to bottom and forked.

It needs the ``trainer`` extra (Hydra, gymnasium, tqdm): ``pip install "torchrl-lb[trainer]"``.
"""

from torchrl_lb._extras import require

for _module in ("omegaconf", "hydra", "gymnasium", "tqdm"):
    require(_module, "trainer")
