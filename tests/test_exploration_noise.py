"""DDPG/TD3 action noise as the trainer collects with it: ``algo.noise=ou`` is TorchRL's Ornstein-Uhlenbeck
process, correlated in time, carried across collector batches and restarted at each episode start; ``gaussian``
is independent each step."""

import pytest
import torch
from trainer_configs import config

from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.builders import make_collector
from torchrl_lb.trainer.envs import env_factory

SIGMA, DT = 0.3, 0.01
EPISODE = 20


def _collected_noise(noise: str) -> tuple[torch.Tensor, torch.Tensor]:
    """The noise added to the actor's action in 600 frames (30 episodes, batches of 45 that cut episodes), with
    each row's step in its episode."""
    cfg = config(
        "env=mountaincar_continuous",
        "algo=td3",
        f"algo.noise={noise}",
        f"algo.sigma_init={SIGMA}",
        f"algo.sigma_end={SIGMA}",
        f"env.max_episode_steps={EPISODE}",
    )
    torch.manual_seed(0)
    algo = build_algorithm(cfg.algo, env_factory(cfg.env, 1)())
    collector = make_collector(
        cfg.collector, cfg.env, algo, frames_per_batch=45, total_frames=630, init_random_frames=0, seed=0
    )
    batches = list(collector)
    collector.shutdown()
    data = torch.cat(batches)
    # The untrained actor stays well inside the action box, so nothing is clipped: action = tanh(param) + noise.
    assert torch.tanh(data["param"]).abs().max() < 0.5
    return (data["action"] - torch.tanh(data["param"])).squeeze(-1), data["step_count"].squeeze(-1)


def test_ou_noise_is_a_process_carried_across_batches_and_restarted_each_episode():
    noise, step = _collected_noise("ou")
    assert (step == 0).sum() >= 30 and step.max() == EPISODE - 1
    inside = step[1:] > 0  # consecutive rows of one episode, across batch boundaries too
    increments = noise[1:][inside] - (1 - 0.15 * DT) * noise[:-1][inside]
    assert increments.std() == pytest.approx(SIGMA * DT**0.5, rel=0.15)  # sigma * sqrt(dt) per step
    # At each episode start the process is one increment from 0; late in an episode it has wandered.
    assert noise[step == 0].std() == pytest.approx(SIGMA * DT**0.5, rel=0.3)
    assert noise[step == EPISODE - 1].std() > 3 * SIGMA * DT**0.5
    assert torch.corrcoef(torch.stack([noise[1:][inside], noise[:-1][inside]]))[0, 1] > 0.8


def test_gaussian_noise_is_independent_each_step():
    noise, step = _collected_noise("gaussian")
    inside = step[1:] > 0
    assert noise.std() == pytest.approx(SIGMA, rel=0.15)
    assert torch.corrcoef(torch.stack([noise[1:][inside], noise[:-1][inside]]))[0, 1].abs() < 0.15


def test_unknown_noise_is_refused_when_composing():
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException, match="algo.noise=pink"):
        config("env=mountaincar_continuous", "algo=td3", "algo.noise=pink")
