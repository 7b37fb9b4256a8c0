"""Off-policy training with or without value target lower bounding, configured by Hydra.

    python sota-implementations/train.py env=mountaincar algo=dqn method=lb_dr seed=3
    python sota-implementations/train.py -m method=none,lb_dr seed=0,1,2
"""
from __future__ import annotations

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from torchrl_lb.trainer import train


@hydra.main(config_path="../configs", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> None:
    train(cfg, run_dir=HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    main()
