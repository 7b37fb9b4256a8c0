"""gSDE exploration for the SAC family (``algo.exploration=gsde``): the noise ``z @ (std * eps)`` on the actor's
features keeps its matrix ``eps`` across steps and collector batches, draws it again at each episode start and
every ``gsde_resample_every`` steps, and the losses train the shared ``log_std``; a resumed run is exact."""

import pytest
import torch
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type
from trainer_configs import SMOKE, config, train

from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.gsde import LATENT_KEY

GSDE = ["env=mountaincar_continuous", "algo.exploration=gsde", "algo.gsde_log_std_init=0.0"]


def _collect(resample_every: int, frames_per_batch: int, batches: int):
    """Collected rows and, per row, the ``eps`` that explains its action: one feature (its bias raised so that
    the ReLU is active), one action, so ``noise = z * std * eps`` gives ``eps`` exactly."""
    torch.manual_seed(0)
    cfg = config("algo=sac", *GSDE, "algo.hidden=[1]", f"algo.gsde_resample_every={resample_every}")
    env = env_factory(cfg.env)()
    env.set_seed(0)
    algo = build_algorithm(cfg.algo, env)
    features, head = algo.exploration_policy[0], algo.exploration_policy[1].head
    with torch.no_grad():
        [layer for layer in features.modules() if isinstance(layer, torch.nn.Linear)][0].bias.add_(5.0)
    collector = Collector(
        env, algo.exploration_policy, frames_per_batch=frames_per_batch, total_frames=frames_per_batch * batches
    )
    data = torch.cat([batch.clone() for batch in collector])
    collector.shutdown()
    with torch.no_grad():
        out = features(data.clone())
        low, high = env.action_spec.space.low, env.action_spec.space.high
        squashed = 2 * (data["action"] - low) / (high - low) - 1
        noise = (torch.atanh(squashed) - out["loc"]).squeeze(-1)
        eps = noise / (out[LATENT_KEY].squeeze(-1) * head.log_std.exp().squeeze())
    assert (out[LATENT_KEY] > 1).all()
    return eps, data


def test_noise_matrix_is_held_between_draws_across_collector_batches():
    eps, data = _collect(resample_every=6, frames_per_batch=4, batches=3)
    assert data["step_count"].squeeze(-1).tolist() == list(range(12))  # one episode (999 steps long)
    # draws at steps 0 and 6; the batches end after steps 3 and 7, so both windows cross a batch boundary
    torch.testing.assert_close(eps[0:6], eps[0].expand(6), atol=1e-3, rtol=1e-3)
    torch.testing.assert_close(eps[6:12], eps[6].expand(6), atol=1e-3, rtol=1e-3)
    assert abs(eps[6] - eps[0]) > 1e-2


def test_without_gsde_the_noise_is_drawn_each_step():
    """The check above can fail: the independent exploration's implied noise changes every step."""
    torch.manual_seed(0)
    cfg = config("algo=sac", "env=mountaincar_continuous", "algo.hidden=[1]")
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    with set_exploration_type(ExplorationType.RANDOM):
        data = env.rollout(6, algo.exploration_policy, break_when_any_done=False)
    assert len(set(data["action"].squeeze(-1).tolist())) == 6


def test_noise_is_drawn_again_at_an_episode_start():
    """With no periodic draw, the matrix changes only where ``is_init`` marks a new episode."""
    torch.manual_seed(0)
    cfg = config("algo=sac", *GSDE, "env.max_episode_steps=5")
    env = env_factory(cfg.env)()
    env.set_seed(0)
    algo = build_algorithm(cfg.algo, env)
    data = env.rollout(10, algo.exploration_policy, break_when_any_done=False)
    eps = data["_gsde_eps"]
    same = [bool((eps[i] == eps[i - 1]).all()) for i in range(1, 10)]
    assert data["is_init"].squeeze(-1).tolist() == [True, False, False, False, False] * 2
    assert same == [True, True, True, True, False, True, True, True, True]


def test_collected_batches_store_no_noise_or_features():
    _, data = _collect(resample_every=0, frames_per_batch=4, batches=1)
    assert "_gsde_eps" not in data.keys() and LATENT_KEY not in data.keys()


@pytest.mark.parametrize("algo", ["sac", "redq", "crossq"])
def test_losses_train_the_shared_log_std(algo, tmp_path):
    torch.manual_seed(0)
    cfg = config(f"algo={algo}", *GSDE)
    env = env_factory(cfg.env)()
    built = build_algorithm(cfg.algo, env)
    data = env.rollout(8, built.exploration_policy, break_when_any_done=False)
    losses = built.loss(data.exclude("_gsde_eps", LATENT_KEY))
    losses["loss_actor"].backward()
    log_std = built.exploration_policy[1].head.log_std
    assert log_std.grad is not None and log_std.grad.abs().sum() > 0
    train(config(f"algo={algo}", *GSDE, *SMOKE), run_dir=tmp_path)  # the trainer runs it


def test_gsde_resumes_exactly(tmp_path):
    from test_trainer_resume import _assert_resuming_from_first_checkpoint_logs_the_same

    run = [
        "algo=sac",
        *GSDE,
        "algo.gsde_resample_every=16",
        "method=lb_dr",
        *SMOKE[1:],
        "total_frames=1500",
        "algo.updates_per_batch=3",
        "checkpoint.every_frames=500",
        "checkpoint.keep=100",
        "eval.every_frames=500",
    ]
    _assert_resuming_from_first_checkpoint_logs_the_same(run, tmp_path)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["algo=sac", "env=pendulum", "algo.exploration=gsde", "method=retrace"], "retrace"),
        (["algo=sac", "env=pendulum", "algo.gsde_resample_every=-1"], "gsde_resample_every"),
    ],
)
def test_bad_gsde_settings_are_refused(overrides, message):
    from torchrl_lb.trainer.validation import check_config

    with pytest.raises(ValueError, match=message):
        check_config(config(*overrides))


def test_no_noise_outside_random_exploration():
    torch.manual_seed(0)
    cfg = config("algo=sac", *GSDE)
    env = env_factory(cfg.env)()
    algo = build_algorithm(cfg.algo, env)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        explored = env.rollout(3, algo.exploration_policy, break_when_any_done=False)
    low, high = env.action_spec.space.low, env.action_spec.space.high
    torch.testing.assert_close(explored["action"], low + (high - low) * (torch.tanh(explored["loc"]) + 1) / 2)


def test_expln_std_is_sb3s_and_exp_stays_the_default():
    """SB3's ``use_expln``: ``exp(log_std)`` where ``log_std <= 0``, ``log1p(log_std) + 1`` above (its epsilon 1e-6
    inside the log), continuous at 0; without it, ``exp``. The scale the losses see uses the same ``std``."""
    from torchrl_lb.trainer.gsde import GSDEHead

    values = torch.tensor([[-3.0, -1.0, 0.0, 0.5, 2.0]]).T  # [latent 5, action 1]
    sb3 = torch.tensor(
        [
            [
                torch.tensor(-3.0).exp(),
                torch.tensor(-1.0).exp(),
                1.0,
                torch.tensor(0.5 + 1e-6).log1p() + 1,
                torch.tensor(2.0 + 1e-6).log1p() + 1,
            ]
        ]
    ).T
    expln, plain = GSDEHead(5, 1, expln=True), GSDEHead(5, 1)
    with torch.no_grad():
        expln.log_std.copy_(values)
        plain.log_std.copy_(values)
    torch.testing.assert_close(expln.std(), sb3)
    torch.testing.assert_close(plain.std(), values.exp())
    latent = torch.ones(1, 5)
    _, scale = expln(latent)
    torch.testing.assert_close(scale, (sb3.square().sum() + 1e-6).sqrt().reshape(1, 1))
    cfg = config("algo=crossq", *GSDE, "algo.gsde_expln=true")
    algo = build_algorithm(cfg.algo, env_factory(cfg.env)())
    assert algo.exploration_policy[1].head.expln
