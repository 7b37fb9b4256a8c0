"""Configs are validated before anything trains: every numeric knob in its range, impossible combinations and
lb-DR on stochastic envs refused, output places writable. Every shipped bundle passes."""

from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from trainer_configs import CONFIG_DIR, SMOKE, config, train

from torchrl_lb.trainer.ranges import Range, knob, range_of
from torchrl_lb.trainer.validation import check_config, check_outputs, env_stochasticity, knob_ranges

EXPERIMENTS = sorted(path.stem for path in (Path(CONFIG_DIR) / "experiment").glob("*.yaml"))
ALGO_METHODS = [
    ("dqn", "cartpole", method)
    for method in ("none", "lb_dr", "nstep", "nstep_lb_dr", "td_lambda", "retrace", "opt_tight", "q_lb")
] + [
    ("sac", "pendulum", "lb_dr"),
    ("td3", "pendulum", "lb_dr"),
    ("ddpg", "fetch_reach", "her"),
    ("ddpg", "fetch_push", "lb_dr_gd"),
    ("discrete_sac", "cartpole", "lb_dr"),
]


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_shipped_bundle_passes(experiment):
    check_config(config(f"experiment={experiment}"))


@pytest.mark.parametrize("algo,env,method", ALGO_METHODS)
def test_defaults_pass(algo, env, method):
    check_config(config(f"algo={algo}", f"env={env}", f"method={method}"))


@pytest.mark.parametrize(
    "override,message",
    [
        ("algo.batch_size=0", r"algo.batch_size must be in \[1, inf\], got 0"),
        ("eval.episodes=0", r"eval.episodes must be in \[1, inf\], got 0"),
        ("algo.lr=0", r"algo.lr must be in \(0, inf\]"),
        ("algo.lr=-1e-3", "algo.lr"),
        ("algo.gamma=1.5", r"algo.gamma must be in \(0, 1\]"),
        ("algo.gamma=0", "algo.gamma"),
        ("algo.updates_per_batch=0", "algo.updates_per_batch"),
        ("algo.eps_end=1.5", "algo.eps_end"),
        ("algo.eps_anneal_frames=0", "algo.eps_anneal_frames"),
        ("algo.hidden=[64,0]", "algo.hidden"),
        ("total_frames=0", "total_frames"),
        ("seed=-1", "seed"),
        ("eval.every_frames=0", "eval.every_frames"),
        ("eval.epsilon=2", "eval.epsilon"),
        ("checkpoint.every_frames=-5", "checkpoint.every_frames"),
        ("num_threads=0", "num_threads"),
        ("collector.num_envs=0", "collector.num_envs"),
        ("algo.lr=nan", "algo.lr"),
        ("algo.adam_beta1=1.0", r"algo.adam_beta1 must be in \[0, 1\)"),
        ("algo.policy_delay=0", "algo.policy_delay"),
    ],
)
def test_out_of_range_knobs_are_refused(override, message):
    with pytest.raises(ValueError, match=message):
        check_config(config(override))


@pytest.mark.parametrize(
    "overrides,accepted",
    [
        (["algo.loss_function=huber"], "l2, smooth_l1, l1"),
        (["algo.optimizer=sgd"], "adam, rmsprop"),
        (["algo.network=resnet"], "mlp, nature_cnn, minatar_cnn"),
        (["env.kind=dm_control"], "gym, minatar, atari"),
        (["buffer.storage=disk"], "tensor, memmap"),
        (["eval.policy=greedy"], "deterministic, epsilon"),
        (["algo=td3", "env=pendulum", "algo.noise=pink"], "gaussian, ou"),
        (["algo=sac", "env=pendulum", "algo.exploration=pink"], "independent, gsde"),
        (["collector.kind=threads"], "single, multi_sync, multi_async, ray"),
        (["logger.kind=neptune"], "csv, tensorboard, wandb, mlflow"),
    ],
)
def test_closed_choices_are_refused_when_composing_naming_the_accepted_ones(overrides, accepted):
    """Every closed set of values is an enum of the schema (torchrl_lb.trainer.choices): Hydra refuses another
    value as it composes the config, before the trainer's checks run."""
    with pytest.raises(ConfigCompositionException) as refused:
        config(*overrides)
    chain, error = [], refused.value
    while error is not None:
        chain.append(str(error))
        error = error.__cause__ or error.__context__
    assert any(f"expected one of [{accepted}]" in text for text in chain), chain


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["algo=redq", "env=pendulum", "algo.sub_sample_len=10"], "must be below algo.num_qvalue_nets"),
        (["algo=redq", "env=pendulum", "algo.num_qvalue_nets=1"], "algo.num_qvalue_nets"),
        (["algo=crossq", "env=pendulum", "algo.batch_renorm_momentum=0"], "algo.batch_renorm_momentum"),
        (["algo=crossq", "env=pendulum", "algo.batch_renorm_eps=0"], "algo.batch_renorm_eps"),
    ],
)
def test_ensemble_and_renormalisation_knobs_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        check_config(config(*overrides))


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["algo.frames_per_batch=2.5"], "frames_per_batch"),  # a float where an integer belongs
        (["algo.buffer_size=true"], "buffer_size"),  # a bool where an integer belongs
        (["algo.lr=fast"], "lr"),
        (["algo.learning_rate=1e-3"], "learning_rate"),  # a misspelt key
        (["algo.tau=0.1"], "tau"),  # another algorithm's key: DQN has no soft target updates
        (["env.max_steps=10"], "max_steps"),
        (["method=lb_dr", "method.n_steps=3"], "n_steps"),  # another method's key
        (["method=nstep", "method.n_steps=three"], "n_steps"),
        (["collector.workers=4"], "workers"),
    ],
)
def test_the_schema_refuses_unknown_keys_and_wrong_types_when_composing(overrides, message):
    """Hydra structured configs (torchrl_lb.trainer.config): a key no schema declares, or a value of the wrong
    type, is refused while the config is composed, before any check or build."""
    with pytest.raises(ConfigCompositionException, match=message):
        config(*overrides)


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["+algo.batchsize=32"], r"algo\.batchsize \(did you mean algo\.batch_size\?\)"),
        (["+env.max_steps=10"], r"env\.max_steps"),
        (["method=lb_dr", "+method.alpah=0.5"], r"method\.alpah \(did you mean method\.alpha\?\)"),
        (["method=lb_dr", "+method.n_steps=3"], r"method\.n_steps"),  # another method's key
        (["+algo.tau=0.1"], r"algo\.tau"),  # another algorithm's key: DQN has no soft target updates
        (["+eval.episode=3"], r"eval\.episode \(did you mean eval\.episodes\?\)"),
        (["+collector.workers=4"], r"collector\.workers"),
        (["+seeds=3"], r"seeds \(did you mean seed\?\)"),
        (["+logger.kwarg.offline=true"], r"logger\.kwarg \(did you mean logger\.kwargs\?\)"),
    ],
)
def test_a_key_added_with_plus_that_the_schema_does_not_declare_is_refused(overrides, message):
    """Hydra lets `+` add a key to a structured config, where nothing would read it: refused by its dotted path."""
    with pytest.raises(ValueError, match=f"Unknown config key: {message}"):
        check_config(config(*overrides))


def test_a_misspelt_plus_key_is_refused_before_anything_is_built_and_open_dicts_stay_open(tmp_path):
    with pytest.raises(ValueError, match=r"algo\.batchsize \(did you mean algo\.batch_size\?\)"):
        train(config(*SMOKE, "+algo.batchsize=32"), run_dir=tmp_path / "run")
    assert not (tmp_path / "run").exists()
    with pytest.raises(ValueError, match=r"Unknown config keys: env\.foo; algo\.bar"):
        check_config(config("+env.foo=1", "+algo.bar=2"))
    # the dict fields are passed on as they are: any key may be added to them
    check_config(
        config(
            "+env.make_kwargs.render_mode=rgb_array",
            "collector=ray",
            "+collector.ray_init.num_cpus=2",
            "logger=wandb",
            "+logger.kwargs.wandb_kwargs.group=g",
        )
    )


def test_every_default_is_declared_in_the_schema():
    """The composed default config holds every key of the schema, with the schema's defaults."""
    from torchrl_lb.trainer.config import DQNConfig, TrainConfig

    cfg = config()
    assert OmegaConf.get_type(cfg) is TrainConfig and OmegaConf.get_type(cfg.algo) is DQNConfig
    assert OmegaConf.to_container(cfg.algo) == OmegaConf.to_container(OmegaConf.structured(DQNConfig))
    assert cfg.total_frames == TrainConfig.total_frames and cfg.eval.episodes == 5


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["algo=sac", "env=pendulum", "algo.tau=0"], "algo.tau"),
        (["algo=td3", "env=pendulum", "algo.sigma_init=-0.1"], "algo.sigma_init"),
        (["algo=ddpg", "env=pendulum", "algo.random_eps=1.2"], "algo.random_eps"),
        (["method=lb_dr", "method.alpha=1.5"], "method.alpha"),
        (["algo=ddpg", "env=fetch_reach", "method=her", "method.her_ratio=-0.1"], "method.her_ratio"),
        (["method=nstep", "method.n_steps=0"], "method.n_steps"),
        (["method=td_lambda", "method.lmbda=1.1"], "method.lmbda"),
        (["method=td_lambda", "method.slice_len=0"], "method.slice_len"),
    ],
)
def test_algo_and_method_knobs_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        check_config(config(*overrides))


@pytest.mark.parametrize(
    "overrides,message",
    [
        (["total_frames=500", "algo.init_random_frames=1000"], "no update would ever run"),
        (["total_frames=1000", "algo.init_random_frames=1000"], "no update would ever run"),
        (["total_frames=50", "algo.frames_per_batch=100", "algo.init_random_frames=0"], "nothing would be collected"),
        (["method=opt_tight", "algo.batch_size=8"], r"method.slice_len must be in \[1, algo.batch_size=8\]"),
        (["algo=dqn", "algo.policy_delay=2"], "algo=dqn has no actor"),
    ],
)
def test_impossible_combinations_are_refused(overrides, message):
    with pytest.raises(ValueError, match=message):
        check_config(config(*overrides))


def test_refused_before_anything_trains(tmp_path):
    with pytest.raises(ValueError, match="algo.batch_size"):
        train(config(*SMOKE, "algo.batch_size=0"), run_dir=tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_a_checkpoint_path_that_is_a_file_is_refused_before_training(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "checkpoints").write_text("not a directory")
    with pytest.raises(ValueError, match="checkpoint directory .* is a file"):
        train(config(*SMOKE, "checkpoint.every_frames=200"), run_dir=run_dir)
    assert not (run_dir / "logs").exists()  # refused before the logger or anything else was made


def test_unwritable_and_file_outputs_are_refused(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("")
    with pytest.raises(ValueError, match="run directory .* is a file"):
        check_outputs(config(), a_file)
    with pytest.raises(ValueError, match="not writable"):
        check_outputs(config(), a_file / "below_a_file")
    with pytest.raises(ValueError, match="buffer.scratch_dir .* is a file"):
        check_outputs(config("buffer.storage=memmap", f"buffer.scratch_dir={a_file}"), tmp_path / "run")
    check_outputs(config("buffer.storage=memmap", f"buffer.scratch_dir={tmp_path / 'scratch'}"), tmp_path / "run")
    assert (tmp_path / "scratch").is_dir()


@pytest.mark.parametrize(
    "overrides,reason",
    [
        (["env=atari_breakout", "env.name=Breakout-v4"], r"random 2 to 4 frames per step \(frameskip=\(2, 5\)\)"),
        (["env=atari_breakout", "env.name=ALE/Breakout-v5"], "sticky actions"),
        (["env=atari_breakout", "env.name=Breakout-v0"], "sticky actions"),
        (["env=atari_breakout", "env.repeat_action_probability=0.25"], "sticky actions"),
        (["env=cartpole", "env.name=FrozenLake-v1"], "is_slippery=True"),
        (["env=cartpole", "env.name=Taxi-v4", "+env.make_kwargs.is_rainy=true"], "is_rainy=True"),
        (["env=cartpole", "env.name=CliffWalking-v1", "+env.make_kwargs.is_slippery=true"], "is_slippery=True"),
        (["env=cartpole", "env.name=LunarLander-v3"], "engine impulse"),
        (["env=cartpole", "env.name=Blackjack-v1"], "cards"),
        (["env=cartpole", "env.stochastic=true"], "env.stochastic"),
    ],
)
def test_lb_dr_is_refused_on_stochastic_envs(overrides, reason):
    cfg = config(*overrides, "method=lb_dr")
    with pytest.raises(ValueError, match=reason):
        check_config(cfg)
    check_config(config(*overrides, "method=lb_dr", "method.alpha=0.5"))  # a mixed target accepts the bias
    check_config(config(*overrides, "method=lb_dr", "method.allow_stochastic=true"))
    check_config(config(*overrides, "method=none"))


@pytest.mark.parametrize(
    "overrides",
    [
        ["env=atari_breakout"],
        ["env=cartpole"],
        ["env=mountaincar"],
        ["env=acrobot"],
        ["env=cartpole", "env.name=CliffWalking-v1"],
        ["env=cartpole", "env.name=FrozenLake-v1", "+env.make_kwargs.is_slippery=false"],
    ],
)
def test_deterministic_envs_pass(overrides):
    cfg = config(*overrides, "method=lb_dr")
    assert env_stochasticity(cfg.env) is None
    check_config(cfg)


def test_range_error_messages():
    assert Range(1, integer=True).error(0) == "must be in [1, inf]"
    assert Range(0.0, 1.0, low_open=True).error(0.0) == "must be in (0, 1]"
    assert Range(nullable=True).error(None) is None
    assert Range().error(None) == "must be set"
    assert Range(integer=True).error(1.0) == "must be an integer"
    assert Range().error("1") == "must be a number"


def test_ranges_are_declared_with_their_fields_and_follow_the_algorithm_and_method():
    ranges = knob_ranges(config("algo=redq", "env=pendulum", "method=td_lambda"))
    assert str(ranges["algo.gamma"]) == "(0, 1]" and str(ranges["algo.num_qvalue_nets"]) == "[2, inf]"
    assert str(ranges["method.lmbda"]) == "[0, 1]" and str(ranges["eval.epsilon"]) == "[0, 1]"
    assert "algo.eps_end" not in ranges and "method.her_ratio" not in ranges  # DQN's and HER's knobs
    assert "algo.eps_end" in knob_ranges(config("algo=dqn", "method=her", "env=fetch_reach"))
    assert len(ranges) >= 40 and all(
        key.split(".")[0]
        in {"seed", "total_frames", "num_threads", "checkpoint", "eval", "env", "collector", "algo", "method"}
        for key in ranges
    )


def test_a_redeclared_field_keeps_the_range_of_the_class_it_extends():
    import dataclasses

    from torchrl_lb.trainer import validation
    from torchrl_lb.trainer.config import SACConfig

    @dataclasses.dataclass
    class Base:
        tau: float = knob(0.05, Range(0.0, 1.0, low_open=True))

    @dataclasses.dataclass
    class Sub(Base):
        tau: float = 0.005  # a new default, no range of its own

    assert range_of(dataclasses.fields(Sub)[0]) is None
    assert str(validation._knob_ranges(None, Sub, "algo.")["algo.tau"]) == "(0, 1]"
    assert str(validation._knob_ranges(None, SACConfig, "algo.")["algo.tau"]) == "(0, 1]"
