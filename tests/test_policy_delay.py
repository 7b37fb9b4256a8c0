"""``algo.policy_delay`` (TD3's and CrossQ's delayed actor) and ``algo.adam_beta1``: off the actor's turn the
objective holds no actor term, every actor parameter gets no gradient and Adam leaves it, and its moments, as they
were; the critics step every update. A delay of 1 is the sum of every term, as before."""

import pytest
import torch
from trainer_configs import SMOKE, config, replay_buffer, train
from torchrl.collectors import Collector
from torchrl.envs.utils import RandomPolicy

from torchrl_lb.trainer.algorithms import ACTOR_TERMS, build_algorithm, objective
from torchrl_lb.trainer.envs import env_factory

# every algorithm with an actor, and an env it runs on; ddpg with HER's action penalty (an actor term)
ACTOR_CRITIC = {
    "ddpg": ["env=pendulum", "algo.action_l2=0.05"],
    "td3": ["env=pendulum"],
    "sac": ["env=pendulum"],
    "redq": ["env=pendulum"],
    "crossq": ["env=pendulum"],
    "discrete_sac": ["env=cartpole"],
    "sac_gsde": ["env=mountaincar_continuous", "algo.exploration=gsde"],
}


def _loss_terms(name: str):
    """An algorithm's loss terms on a batch of random-policy rows, as the loop computes them."""
    torch.manual_seed(0)
    cfg = config(f"algo={name.split('_gsde')[0]}", *ACTOR_CRITIC[name], "algo.batch_size=32")
    make = env_factory(cfg.env)
    algo = build_algorithm(cfg.algo, make())
    collector = Collector(make, RandomPolicy(make().action_spec), frames_per_batch=64, total_frames=64)
    collector.set_seed(0)
    rb = replay_buffer(cfg)
    for data in collector:
        rb.extend(data)
    collector.shutdown()
    batch = rb.sample()
    losses = algo.loss(batch)
    for key, term in algo.extra_losses.items():
        losses[key] = term(batch)
    return algo, losses


def test_objective_keeps_every_term_on_the_actors_turn_and_drops_only_the_actors_off_it():
    losses = {
        "loss_actor": torch.tensor(1.0),
        "loss_qvalue": torch.tensor(2.0),
        "loss_alpha": torch.tensor(4.0),
        "loss_action_l2": torch.tensor(8.0),
        "loss_tightening": torch.tensor(16.0),
        "alpha": torch.tensor(32.0),
        "entropy": torch.tensor(64.0),
    }
    assert float(objective(losses)) == 31.0 == float(objective(losses, actor_step=True))
    assert float(objective(losses, actor_step=False)) == 18.0  # the critic's and a method's penalty
    assert ACTOR_TERMS == {"loss_actor", "loss_alpha", "loss_action_l2"}


@pytest.mark.parametrize("name", sorted(ACTOR_CRITIC))
def test_off_the_actors_turn_no_actor_parameter_moves(name):
    algo, losses = _loss_terms(name)
    assert ACTOR_TERMS & set(losses.keys())  # the algorithm has actor terms, and the names are TorchRL's
    actor = list(algo.loss.actor_network_params.values(True, True))
    alpha = [algo.loss.log_alpha] if isinstance(getattr(algo.loss, "log_alpha", None), torch.nn.Parameter) else []
    assert {id(p) for p in algo.actor_parameters()} == {id(p) for p in actor + alpha}
    critic_ids = {id(p) for p in actor + alpha}
    params = list(algo.loss.parameters())
    optimizer = torch.optim.Adam(params, lr=1e-2)
    algo.backward(losses, actor_step=False)
    assert all(p.grad is None for p in actor + alpha)
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in params if id(p) not in critic_ids)
    before = [p.detach().clone() for p in actor + alpha]
    optimizer.step()
    assert all(torch.equal(b, p) for b, p in zip(before, actor + alpha))
    assert all(p not in optimizer.state for p in actor + alpha)  # no moments either: as if it never stepped


@pytest.mark.parametrize("name", ["td3", "crossq"])
def test_on_the_actors_turn_the_actor_gets_its_gradient(name):
    algo, losses = _loss_terms(name)
    algo.backward(losses, actor_step=True)
    actor = list(algo.loss.actor_network_params.values(True, True))
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in actor)


def test_the_crossq_parity_bundle_runs_with_its_delay_and_betas(tmp_path):
    """``experiment=mountaincar_continuous_crossq`` (the RL Zoo's CrossQ): delayed actor, beta1 0.5, expln gSDE."""
    cfg = config("experiment=mountaincar_continuous_crossq", "method=lb_dr", *SMOKE)
    assert (cfg.algo.name, cfg.algo.policy_delay, cfg.algo.adam_beta1, cfg.algo.gsde_expln) == ("crossq", 2, 0.5, True)
    metrics = train(cfg, run_dir=tmp_path)
    assert metrics["frames"] == 400 and "train/loss_actor" in metrics and "lower_bound/frac_bound_higher" in metrics
