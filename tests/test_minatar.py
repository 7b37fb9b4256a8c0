"""MinAtar: the env configs (channel-first float frames, sticky actions off), the determinism each config declares
(checked against the games themselves), the refusal of lb-DR on the stochastic ones, MinAtar's reference network
and optimiser, and the trainer on tiny budgets."""

import pytest
from hydra.errors import ConfigCompositionException
import torch
from trainer_configs import SMOKE, config, train

from torchrl_lb.envs.minatar import GAMES, make
from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.builders import make_optimizer
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.networks import MinAtarCNN
from torchrl_lb.trainer.validation import check_config

pytest.importorskip("minatar")

ENVS = {
    "Asterix": "minatar_asterix",
    "Breakout": "minatar_breakout",
    "Freeway": "minatar_freeway",
    "Seaquest": "minatar_seaquest",
    "SpaceInvaders": "minatar_space_invaders",
}
CHANNELS = {"Asterix": 4, "Breakout": 4, "Freeway": 7, "Seaquest": 10, "SpaceInvaders": 6}


@pytest.mark.parametrize("game", GAMES)
def test_each_game_gives_channel_first_binary_float_frames(game):
    cfg = config(f"env={ENVS[game]}")
    assert cfg.env.kind == "minatar" and cfg.env.make_kwargs.sticky_action_prob == 0.0
    env = env_factory(cfg.env)()
    spec = env.observation_spec["observation"]
    assert spec.shape == (CHANNELS[game], 10, 10) and spec.dtype == torch.float32
    env.set_seed(0)
    data = env.rollout(50, break_when_any_done=False)
    frames = data["observation"]
    assert frames.shape == (50, CHANNELS[game], 10, 10)
    assert set(frames.unique().tolist()) <= {0.0, 1.0} and frames.sum() > 0
    # the same frames as MinAtar's own state, moved channel-first
    raw = make(cfg.env.name, sticky_action_prob=0.0).unwrapped
    raw.reset(seed=3)
    first, _ = make(cfg.env.name, sticky_action_prob=0.0).reset(seed=3)
    assert torch.equal(torch.as_tensor(first), torch.as_tensor(raw.game.state()).permute(2, 0, 1).float())
    env.close()


def _play(name: str, actions: list[int], reseed_after_reset: int | None) -> list:
    """The frames of ``actions`` played from the reset of seed 0 (to the episode's end), MinAtar's random state
    reseeded right after the reset if ``reseed_after_reset`` is given."""
    env = make(name, sticky_action_prob=0.0)
    frame, _ = env.reset(seed=0)
    if reseed_after_reset is not None:
        env.unwrapped.game.seed(reseed_after_reset)  # MinAtar's own seeding: from here on, other draws
    frames = [frame]
    for action in actions:
        frame, _, terminated, truncated, _ = env.step(action)
        frames.append(frame)
        if terminated or truncated:
            break
    return frames


def test_breakout_is_deterministic_once_reset_and_the_other_games_are_not():
    """The ``stochastic`` flag of each config is what the game does: reseeding MinAtar's random state right after
    the reset changes nothing in Breakout (it draws only the ball's side, at reset) or Space Invaders (which
    draws nothing), and changes the frames of Seaquest, Asterix and Freeway (spawns and car speeds drawn during
    the episode)."""
    generator = torch.Generator().manual_seed(0)
    for game in GAMES:
        name = f"MinAtar/{game}-v1"
        num_actions = make(name).action_space.n
        # Played long enough for a draw: Freeway redraws its car speeds each time the chicken crosses (keep moving
        # up, action 1), Seaquest spawns its first enemy after a while (random play drowns first: stay, action 0).
        actions = {"Freeway": [1] * 600, "Seaquest": [0] * 500}.get(
            game, torch.randint(num_actions, (300,), generator=generator).tolist()
        )
        same, reseeded = _play(name, actions, None), _play(name, actions, 12345)
        parted = len(same) != len(reseeded) or any((a != b).any() for a, b in zip(same, reseeded))
        assert parted == config(f"env={ENVS[game]}").env.stochastic, game


@pytest.mark.parametrize("game", ["Seaquest", "Asterix", "Freeway"])
def test_lb_dr_is_refused_on_the_stochastic_games_unless_opted_in(game):
    with pytest.raises(ValueError, match="env.stochastic is set"):
        check_config(config(f"env={ENVS[game]}", "experiment=minatar_dqn", f"env={ENVS[game]}", "method=lb_dr"))
    opted = config("experiment=minatar_dqn", f"env={ENVS[game]}", "method=lb_dr", "method.allow_stochastic=true")
    check_config(opted)
    assert opted.method.allow_stochastic  # the run's config.yaml records the opt-in
    check_config(config("experiment=minatar_dqn", f"env={ENVS[game]}", "method=none"))


def test_sticky_actions_make_breakout_stochastic_too():
    check_config(config("experiment=minatar_dqn", "method=lb_dr"))
    check_config(config("experiment=minatar_dqn", "env=minatar_space_invaders", "method=lb_dr"))
    with pytest.raises(ValueError, match="sticky actions"):
        check_config(config("experiment=minatar_dqn", "method=lb_dr", "env.make_kwargs.sticky_action_prob=0.1"))
    with pytest.raises(ValueError, match="sticky actions"):  # MinAtar's own default, 0.1, when not given
        check_config(config("experiment=minatar_dqn", "method=lb_dr", "~env.make_kwargs.sticky_action_prob"))


def test_the_reference_network_and_optimiser():
    net = MinAtarCNN(4, 10, 10, 3, hidden=128)
    sizes = [tuple(p.shape) for p in net.parameters()]
    assert sizes == [(16, 4, 3, 3), (16,), (128, 16 * 8 * 8), (128,), (3, 128), (3,)]
    assert net(torch.zeros(5, 7, 4, 10, 10)).shape == (5, 7, 3)
    cfg = config("experiment=minatar_dqn")
    algo = build_algorithm(cfg.algo, env_factory(cfg.env)())
    assert isinstance(algo.loss.value_network.module[0].module, MinAtarCNN)
    optimizer = make_optimizer(cfg.algo, algo.loss.parameters())
    assert isinstance(optimizer, torch.optim.RMSprop)
    group = optimizer.param_groups[0]
    assert (group["lr"], group["alpha"], group["eps"], group["momentum"], group["centered"]) == (
        2.5e-4,
        0.95,
        0.01,
        0.95,
        True,
    )


def test_network_choices_are_checked():
    with pytest.raises(ValueError, match="MLP takes vectors"):
        cfg = config("env=minatar_breakout", "algo=dqn")
        build_algorithm(cfg.algo, env_factory(cfg.env)())
    with pytest.raises(ConfigCompositionException, match="algo.network=resnet"):  # not one of the schema's choices
        config("experiment=minatar_dqn", "algo.network=resnet")
    with pytest.raises(ValueError, match="discrete actions"):
        check_config(config("env=pendulum", "algo=ddpg", "algo.network=minatar_cnn"))
    with pytest.raises(ConfigCompositionException, match="algo.optimizer=sgd"):
        config("experiment=minatar_dqn", "algo.optimizer=sgd")
    with pytest.raises(ValueError, match="C x H x W"):
        cfg = config("env=cartpole", "algo=dqn", "algo.network=minatar_cnn")
        build_algorithm(cfg.algo, env_factory(cfg.env)())


@pytest.mark.parametrize(
    "experiment, overrides",
    [
        ("minatar_dqn", ["method=none"]),
        ("minatar_dqn", ["method=lb_dr"]),
        ("minatar_dqn", ["method=nstep_lb_dr"]),
        ("minatar_dqn", ["env=minatar_seaquest", "method=lb_dr", "method.allow_stochastic=true"]),
        ("minatar_discrete_sac", ["method=lb_dr"]),
    ],
)
def test_the_trainer_trains_on_minatar(experiment, overrides, tmp_path):
    cfg = config(f"experiment={experiment}", *SMOKE, *overrides)
    assert cfg.algo.name == ("dqn" if experiment == "minatar_dqn" else "discrete_sac")
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] >= 400 and "eval/return" in metrics
    assert (tmp_path / "config.yaml").exists()
