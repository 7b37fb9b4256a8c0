"""The compiled gradient step (``compile.enabled=true``) learns what the eager one does."""

from __future__ import annotations

import copy
import warnings

import pytest
import torch
from trainer_configs import config

from torchrl_lb.trainer.algorithms import build_algorithm
from torchrl_lb.trainer.config import CompileConfig
from torchrl_lb.trainer.envs import env_factory
from torchrl_lb.trainer.methods import attach_bounds, make_method, make_storage
from torchrl_lb.trainer.update import gradient_step, maybe_compile

UPDATES = 1000
#: Inductor fuses and reorders float32 arithmetic, so one step of the two paths rounds differently: measured here,
#: at most 3.7e-7 relative on the loss and 1.2e-7 on a parameter after a step, over the 1,000 updates. (Left to run on their own, the two
#: copies drift apart as DQN training does for any float difference: an argmax between two near-equal Q values
#: flips, after about 130 updates here. So each update starts both copies from the same state.)
LOSS_RTOL, PARAM_ATOL = 1e-4, 1e-5


def _trainer_parts(seed: int = 0):
    """The algorithm, buffer and optimiser of experiment=cartpole_dqn with lb-DR, as train.py builds them (a
    smaller network and batch), the buffer filled with random-action frames."""
    from torchrl.collectors import Collector
    from torchrl.envs.utils import RandomPolicy

    cfg = config("experiment=cartpole_dqn", "method=lb_dr", "algo.hidden=[64,64]", "algo.batch_size=32")
    make = env_factory(cfg.env)
    torch.manual_seed(seed)
    algo = build_algorithm(cfg.algo, make())
    method = make_method(cfg)
    rb = method.replay_buffer(
        make_storage(cfg.buffer, cfg.algo.buffer_size), cfg.algo.batch_size, cfg.algo.gamma, cfg.env
    )
    extra = {**algo.extra_losses, **method.prepare_loss(algo, rb, cfg.algo.gamma, cfg.env)}
    attach_bounds(method, algo.loss, rb, cfg.algo.gamma, cfg.env)  # train.py's two lines
    collector = Collector(make, RandomPolicy(make().action_spec), frames_per_batch=500, total_frames=2000)
    collector.set_seed(seed)
    for data in collector:
        method.write(rb, data)
    collector.shutdown()
    optimizer = torch.optim.Adam(algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    return cfg, algo, rb, extra, optimizer


def _copy_state(source_algo, source_optimizer, algo, optimizer) -> None:
    """In place (the compiled graph keeps reading the same tensors): parameters, target parameters, Adam state."""
    with torch.no_grad():
        for mine, theirs in zip(algo.loss.parameters(), source_algo.loss.parameters()):
            mine.copy_(theirs)
        for mine, theirs in zip(algo.loss.buffers(), source_algo.loss.buffers()):
            mine.copy_(theirs)
        for mine, theirs in zip(algo.loss.parameters(), source_algo.loss.parameters()):
            for key, value in source_optimizer.state.get(theirs, {}).items():
                state = optimizer.state[mine]
                if key in state and isinstance(value, torch.Tensor):
                    state[key].copy_(value)
                else:
                    state[key] = value.clone() if isinstance(value, torch.Tensor) else value


def test_compiled_gradient_steps_match_eager_over_a_thousand_updates(tmp_path):
    torch.set_num_threads(1)
    cfg, algo, rb, extra, optimizer = _trainer_parts()
    assert not extra  # (lb_dr adds no loss term: it installs the bounded estimator)
    twin_algo = copy.deepcopy(algo)
    twin_optimizer = torch.optim.Adam(twin_algo.loss.parameters(), lr=cfg.algo.lr, eps=cfg.algo.adam_eps)
    eager = gradient_step(algo, optimizer, {}, cfg.algo.max_grad_norm)
    compiled = maybe_compile(
        gradient_step(twin_algo, twin_optimizer, {}, cfg.algo.max_grad_norm),
        CompileConfig(enabled=True, cache_dir=str(tmp_path / "inductor")),
    )
    assert compiled is not eager and hasattr(compiled, "_torchdynamo_orig_callable")
    torch.manual_seed(1)
    worst_loss = worst_param = 0.0
    for update in range(UPDATES):
        _copy_state(algo, optimizer, twin_algo, twin_optimizer)
        batch = rb.sample()
        loss_eager = float(eager(batch.clone(), True)["loss"].detach())
        loss_compiled = float(compiled(batch.clone(), True)["loss"].detach())
        worst_loss = max(worst_loss, abs(loss_compiled - loss_eager) / abs(loss_eager))
        worst_param = max(
            worst_param,
            max(
                float((mine - twin).abs().max())
                for mine, twin in zip(algo.loss.parameters(), twin_algo.loss.parameters())
            ),
        )
        if (update + 1) % cfg.algo.target_update_every == 0:
            algo.target_updater.step()
    print(f"worst relative loss difference {worst_loss:.1e}, worst parameter difference {worst_param:.1e}")
    assert worst_loss <= LOSS_RTOL and worst_param <= PARAM_ATOL, (worst_loss, worst_param)
    assert twin_algo.loss.value_estimator.diagnostics["frac_invalid_bound"].item() == 0.0


def test_without_a_cxx_compiler_the_step_runs_eagerly_and_says_so(monkeypatch):
    monkeypatch.setenv("PATH", "")
    monkeypatch.delenv("CXX", raising=False)
    step = object()
    with pytest.warns(UserWarning, match="no C\\+\\+ compiler"):
        assert maybe_compile(step, CompileConfig(enabled=True)) is step
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert maybe_compile(step, CompileConfig(enabled=False)) is step


def test_an_unknown_compile_mode_is_refused(tmp_path):
    from torchrl_lb.trainer.validation import check_config

    with pytest.raises(ValueError, match="compile.mode"):
        check_config(config("experiment=cartpole_dqn", "compile.mode=fastest"))


@pytest.mark.parametrize("experiment,method", [("cartpole_dqn", "lb_dr"), ("mountaincar_continuous_td3", "lb_dr")])
def test_the_trainer_trains_with_the_compiled_step(experiment, method, tmp_path):
    from trainer_configs import SMOKE, run_logs, train

    train(
        config(
            f"experiment={experiment}",
            f"method={method}",
            *SMOKE,
            "algo.hidden=[32,32]",
            "checkpoint.every_frames=0",
            "compile.enabled=true",
            f"compile.cache_dir={tmp_path / 'inductor'}",
        ),
        run_dir=tmp_path,
    )
    logs = run_logs(tmp_path)
    assert "train/loss" in logs or any(name.startswith("train/loss") for name in logs)
    assert all(value == 0.0 for _, value in logs["lower_bound/frac_invalid_bound"])
