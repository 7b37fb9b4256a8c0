"""The trainer's config schema: Hydra structured configs, one dataclass per config group entry.

Every key and its default is declared here (and for methods in :mod:`torchrl_lb.trainer.methods`), so that
Hydra refuses a misspelt key or a value of the wrong type when the config is composed; the YAML files under
``configs/`` only name tasks (``env/``) and bundles of settings (``experiment/``). A key added with ``+``, which
Hydra lets into a structured config, is refused next unless it goes into a dict field (``env.make_kwargs``,
``collector.ray_init``, ``logger.kwargs``), along with ranges and combinations, by
:func:`torchrl_lb.trainer.validation.check_config`.

    python sota-implementations/train.py algo=dqn algo.lr=3e-4 method=lb_dr --cfg job   # the composed config
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, Dict, List, Optional

from omegaconf import MISSING

from torchrl_lb.trainer.choices import (
    ActionNoise,
    CollectorKind,
    EnvKind,
    EvalPolicy,
    Exploration,
    LoggerKind,
    LossFunction,
    Network,
    Optimizer,
    StorageKind,
)
from torchrl_lb.trainer.ranges import COUNT, POSITIVE, POSITIVE_INT, UNIT, Range, knob

__all__ = [
    "TrainConfig",
    "EnvConfig",
    "AlgoConfig",
    "DQNConfig",
    "DiscreteSACConfig",
    "DDPGConfig",
    "TD3Config",
    "SACConfig",
    "REDQConfig",
    "CrossQConfig",
    "algorithm_type",
    "MethodConfig",
    "CollectorConfig",
    "LoggerConfig",
    "BufferConfig",
    "CheckpointConfig",
    "EvalConfig",
]


@dataclass
class EnvConfig:
    """A task: a gymnasium id, built through TorchRL's ``GymWrapper`` (``kind: gym``; ``kind: minatar`` with
    MinAtar's frames channel-first) or TorchRL's Atari pipeline (``kind: atari``)."""

    name: str = MISSING
    kind: EnvKind = EnvKind.gym
    gym_module: Optional[str] = None  # imported first, to register the id (gymnasium_robotics)
    # Extra gymnasium.make arguments (a Pioneer backend); add one with `+env.make_kwargs.<name>=<value>`.
    make_kwargs: Dict[str, Any] = field(default_factory=dict)
    # null: the id's own time limit
    max_episode_steps: Optional[int] = knob(None, Range(1, integer=True, nullable=True))
    reward_threshold: Optional[float] = None  # the return that counts as solved (the report's threshold)
    # The smallest reward per step: bounds the tail of a truncated episode (lb_dr); null: unknown, no bound.
    reward_floor: Optional[float] = knob(None, Range(nullable=True))
    goal_env: bool = False  # goal-conditioned (observation, achieved_goal, desired_goal)
    episodic: bool = False  # a goal env terminates at success (EpisodicGoalWrapper)
    info_keys: List[str] = field(default_factory=list)  # entries of gym's info dict to expose (is_success)
    stochastic: bool = False  # declare the transitions random (lb_dr is then refused)
    # The termination that ends the TD target, if not the env's own (Atari: end-of-life).
    terminated_key: Optional[str] = None
    frame_skip: int = knob(4, POSITIVE_INT)  # Atari
    clip_rewards: bool = False  # Atari: training rewards clipped to [-1, 1]
    # Atari: null keeps the id's own (0 for *NoFrameskip-v4; ALE/*-v5 ids default to 0.25, which lb_dr refuses)
    repeat_action_probability: Optional[float] = knob(None, Range(0.0, 1.0, nullable=True))


@dataclass
class AlgoConfig:
    """What every algorithm has: discount, optimiser, networks, buffer and the replay ratio."""

    # What the algorithm can do, which the methods' and the combination checks read (class attributes, not keys).
    #: discrete actions (the convolutional torsos, epsilon-greedy)
    discrete_actions: ClassVar[bool] = False
    #: an actor network (whose updates algo.policy_delay delays)
    has_actor: ClassVar[bool] = True
    #: its target policy has a density at a stored action (Retrace's traces; a deterministic continuous actor's is 0)
    target_policy_has_density: ClassVar[bool] = True
    #: its loss's critics and target critics can be read as the loss reads them (the value penalties, Retrace's
    #: Q'(s, a), TD(lambda)'s next values)
    critics_readable: ClassVar[bool] = True
    #: its loss discounts a row by gamma ** steps_to_next_obs (n-step rows)
    reads_n_step_discount: ClassVar[bool] = True

    name: str = MISSING
    gamma: float = knob(0.99, Range(0.0, 1.0, low_open=True))
    lr: float = knob(1.0e-3, POSITIVE)
    # anneal lr linearly to this over total_frames (SB3's linear schedule); null: constant
    lr_end: Optional[float] = knob(None, Range(0.0, nullable=True))
    optimizer: Optimizer = Optimizer.adam  # or rmsprop (PyTorch's, centred: MinAtar's reference DQN)
    adam_eps: float = knob(1.0e-7, POSITIVE)
    # Adam's first-moment decay (CrossQ's paper and SB3's CrossQ: 0.5)
    adam_beta1: float = knob(0.9, Range(0.0, 1.0, high_open=True))
    rmsprop_alpha: float = knob(0.95, Range(0.0, 1.0, high_open=True))  # the squared gradient's decay
    rmsprop_eps: float = knob(0.01, POSITIVE)
    rmsprop_momentum: float = knob(0.95, Range(0.0, 1.0, high_open=True))
    rmsprop_centered: bool = True
    hidden: List[int] = field(default_factory=lambda: [64, 64])  # MLP widths
    batch_size: int = knob(128, POSITIVE_INT)
    buffer_size: int = knob(100_000, POSITIVE_INT)
    frames_per_batch: int = knob(100, POSITIVE_INT)  # collected between two rounds of updates
    init_random_frames: int = knob(1000, COUNT)  # uniformly random actions first; no update before
    updates_per_batch: int = knob(25, POSITIVE_INT)
    # The critic's TD error loss: l2, smooth_l1 (Huber) or l1. Each algorithm's default is its TorchRL loss's
    # (l2 for DQN and DDPG, smooth_l1 for TD3 and the SAC family); the paper's is l2 (Eq. 3).
    loss_function: LossFunction = LossFunction.l2
    # clip the gradient's global norm before each step (SB3's DQN: 10)
    max_grad_norm: Optional[float] = knob(None, Range(0.0, low_open=True, nullable=True))
    # Clamp the TD target to [low, high], the range the values lie in (ClippedTDEstimator): HER's DDPG clamps to
    # [-1 / (1 - gamma), 0] for -1/0 rewards (its clip_return). null: no clamp. Bounds apply to the clamped target.
    target_range: Optional[List[float]] = None
    # soft target update every this many gradient updates (HER's DDPG: 40)
    target_update_every: int = knob(1, POSITIVE_INT)
    # The actor's terms (its loss, the entropy temperature's, an action penalty) join every this many updates; the
    # critics' join every update (TD3's and CrossQ's policy delay). 1: every update. Algorithms with an actor only.
    policy_delay: int = knob(1, POSITIVE_INT)
    # Normalise observation (and goal) with running statistics, clipped to +-obs_norm_clip (HER's DDPG).
    obs_norm: bool = False
    obs_norm_clip: float = knob(5.0, POSITIVE)
    # The torso on observations: null picks nature_cnn for stacked Atari frames and mlp otherwise; minatar_cnn is
    # MinAtar's reference network (one 3x3 conv of 16 filters, then cnn_hidden units) on channel-first frames.
    network: Optional[Network] = None
    # width of the convolutional torso's last hidden layer (MinAtar's reference: 128)
    cnn_hidden: int = knob(512, POSITIVE_INT)


@dataclass
class DQNConfig(AlgoConfig):
    """TorchRL's ``DQNLoss``, hard target copies and epsilon-greedy exploration."""

    discrete_actions: ClassVar[bool] = True
    has_actor: ClassVar[bool] = False  # (its greedy target policy counts as one with a density for Retrace)

    name: str = "dqn"
    double_dqn: bool = True
    target_update_interval: int = knob(250, POSITIVE_INT)  # updates between hard target copies
    eps_init: float = knob(1.0, UNIT)
    eps_end: float = knob(0.05, UNIT)
    eps_anneal_frames: int = knob(10_000, POSITIVE_INT)


@dataclass
class DiscreteSACConfig(AlgoConfig):
    """TorchRL's ``DiscreteSACLoss`` with two critics and soft target updates."""

    discrete_actions: ClassVar[bool] = True

    name: str = "discrete_sac"
    loss_function: LossFunction = LossFunction.smooth_l1
    tau: float = knob(0.05, Range(0.0, 1.0, low_open=True))
    target_entropy_weight: float = knob(0.2, Range(0.0, 1.0, low_open=True))
    # e.g. 0.1: the target entropy of 0.9 on one action and 0.1 spread over the others (the paper's Atari SAC)
    target_entropy_spread: Optional[float] = knob(None, Range(0.0, 1.0, low_open=True, high_open=True, nullable=True))


@dataclass
class DDPGConfig(AlgoConfig):
    """TorchRL's ``DDPGLoss``: a deterministic tanh actor with annealed Gaussian action noise."""

    target_policy_has_density: ClassVar[bool] = False

    name: str = "ddpg"
    tau: float = knob(0.05, Range(0.0, 1.0, low_open=True))
    # Action noise: "gaussian" (independent each step; sigma is its std) or "ou" (TorchRL's Ornstein-Uhlenbeck
    # process, theta 0.15, dt 0.01, reset at each episode start; sigma is the process's sigma, as in SB3's
    # OrnsteinUhlenbeckActionNoise): correlated in time, it drives a car up a hill where independent noise cancels.
    noise: ActionNoise = ActionNoise.gaussian
    sigma_init: float = knob(0.5, Range(0.0))
    sigma_end: float = knob(0.1, Range(0.0))
    sigma_anneal_frames: int = knob(20_000, POSITIVE_INT)
    random_eps: float = knob(0.0, UNIT)  # share of uniformly random actions while collecting (HER's DDPG: 0.3)
    action_l2: float = knob(0.0, Range(0.0))  # actor penalty weight on mean((a / a_max)^2) (HER's DDPG: 0.05)


@dataclass
class TD3Config(DDPGConfig):
    """TorchRL's ``TD3Loss``: two critics and a min target (the paper: no target-policy noise by default)."""

    name: str = "td3"
    loss_function: LossFunction = LossFunction.smooth_l1
    policy_noise: float = knob(0.0, Range(0.0))
    noise_clip: float = knob(0.5, Range(0.0))


@dataclass
class SACConfig(AlgoConfig):
    """TorchRL's ``SACLoss`` with a tanh-Gaussian actor and two critics."""

    name: str = "sac"
    loss_function: LossFunction = LossFunction.smooth_l1
    tau: float = knob(0.05, Range(0.0, 1.0, low_open=True))
    alpha_init: float = knob(1.0, POSITIVE)
    fixed_alpha: bool = False
    # Collection noise: "independent" (a fresh draw from the actor's Gaussian each step) or "gsde" (SB3's
    # state-dependent exploration, torchrl_lb.trainer.gsde: a noise matrix held over many steps, applied to the
    # actor's last hidden features; its std starts at exp(gsde_log_std_init) and is learned).
    exploration: Exploration = Exploration.independent
    gsde_log_std_init: float = -3.67  # the RL Zoo's SAC on MountainCarContinuous
    gsde_resample_every: int = knob(0, COUNT)  # steps of an episode between noise draws; 0: at episode starts only
    # std = exp(log_std) (false) or SB3's expln (true: exp below 0, log1p(log_std) + 1 above, so it grows slowly)
    gsde_expln: bool = False


@dataclass
class REDQConfig(SACConfig):
    """TorchRL's ``REDQLoss``: SAC with an ensemble of critics, each target the min over a random subset."""

    critics_readable: ClassVar[bool] = False  # its target is the min over a random pair of its critics
    reads_n_step_discount: ClassVar[bool] = False  # TorchRL's REDQLoss drops steps_to_next_obs before its target

    name: str = "redq"
    tau: float = knob(0.005, Range(0.0, 1.0, low_open=True))
    num_qvalue_nets: int = knob(10, Range(2, integer=True))
    sub_sample_len: int = knob(2, POSITIVE_INT)  # critics in the target's min


@dataclass
class CrossQConfig(SACConfig):
    """TorchRL's ``CrossQLoss``: SAC without target networks (so ``tau`` and ``target_update_every`` do nothing),
    Batch Renormalization in the critics, which see (s, a) and (s', a') in one batch."""

    # no target networks; another forward would move the BatchRenorm statistics
    critics_readable: ClassVar[bool] = False

    name: str = "crossq"
    batch_renorm_momentum: float = knob(0.01, Range(0.0, 1.0, low_open=True))
    batch_renorm_warmup: int = knob(10_000, COUNT)  # updates before the renormalisation corrections are switched on
    batch_renorm_eps: float = knob(1.0e-5, POSITIVE)  # added to the variance (TorchRL's default; SB3's CrossQ: 1e-3)


@dataclass
class CollectorConfig:
    """TorchRL's collectors: ``single`` (this process; ``num_envs > 1`` in a SerialEnv), ``multi_sync`` and
    ``multi_async`` (``num_workers`` processes; async batches interleave and are not bit-reproducible), ``ray``
    (remote collectors, trajectory ids made unique across workers; ``pip install -e ".[ray]"``)."""

    kind: CollectorKind = CollectorKind.single
    num_envs: int = knob(1, POSITIVE_INT)
    num_workers: int = knob(2, POSITIVE_INT)  # multi_sync, multi_async and ray
    sync: bool = False  # ray
    ray_init: Dict[str, Any] = field(default_factory=dict)  # ray.init arguments (e.g. address)


@dataclass
class LoggerConfig:
    """TorchRL's loggers: ``csv`` (one CSV per scalar under ``<run dir>/<experiment>/scalars/``), ``tensorboard``,
    ``wandb`` (offline unless ``kwargs.wandb_kwargs.offline=false``) or ``mlflow`` (a file store in the run
    directory unless ``tracking_uri`` names a server or database)."""

    kind: LoggerKind = LoggerKind.csv
    experiment: str = "logs"
    tracking_uri: Optional[str] = None  # mlflow
    kwargs: Dict[str, Any] = field(default_factory=dict)  # passed on to the logger (wandb_kwargs, mlflow_kwargs)


@dataclass
class BufferConfig:
    storage: StorageKind = StorageKind.tensor  # or memmap (files under scratch_dir: Atari's 1M frames on disk)
    scratch_dir: Optional[str] = None  # memmap only; null: a temporary directory


@dataclass
class CheckpointConfig:
    """TorchRL checkpoints (``torchrl.checkpoint``) under ``<run dir>/checkpoints/frames-<n>/``. Saving changes
    nothing in training: the envs and their unfinished episodes go on. A resumed run cannot continue those
    episodes (gym envs' internal state is not checkpointed), so it closes them as truncated and starts new ones,
    reseeded from the checkpoint's frame count. With ``reset_envs``, every save does the same, so a run killed
    and resumed logs exactly what it logs uninterrupted, at the cost of an episode cut per save. Only resume
    checkpoints you trust: a checkpoint is read by ``torch.load`` and TorchRL's loaders, and its digests catch
    damage, not tampering (:mod:`torchrl_lb.trainer.checkpoint`)."""

    every_frames: int = knob(10_000, COUNT)  # 0 disables checkpoints
    keep: int = knob(2, POSITIVE_INT)  # how many of the latest are kept; may change on resume
    reset_envs: bool = False  # every save also starts new episodes, as a resume does (exact resumes, cut episodes)


@dataclass
class EvalConfig:
    every_frames: int = knob(2000, POSITIVE_INT)
    episodes: int = knob(5, POSITIVE_INT)
    max_steps: int = knob(1000, POSITIVE_INT)
    policy: EvalPolicy = EvalPolicy.deterministic  # or epsilon: a share `epsilon` of the actions random (Atari's 5%)
    epsilon: float = knob(0.05, UNIT)


@dataclass
class CompileConfig:
    """``torch.compile`` of each gradient step (the loss with its bounded target, the backward pass, clipping and
    the optimiser step), as TorchRL's sota scripts compile their update. Without a C++ compiler (which
    inductor's CPU backend needs) the run says so once and trains eagerly. Inductor's caches (on by default, under
    ``cache_dir`` if given, else torch's default directory) keep the compiled graphs between runs, so a sweep
    compiles once per shape."""

    enabled: bool = False
    mode: Optional[str] = None  # torch.compile's mode: null (its default), reduce-overhead, max-autotune, ...
    cache_dir: Optional[str] = None  # TORCHINDUCTOR_CACHE_DIR for the run; null: torch's default


@dataclass
class MethodConfig:
    """What every method's config has: its name. Each method (:mod:`torchrl_lb.trainer.methods`) is a dataclass
    that extends this one with its own keys, registered as ``method/<name>``."""

    name: str = MISSING


@dataclass
class TrainConfig:
    """One run: the task, the algorithm, the method, and how it is collected, stored, evaluated and logged."""

    env: EnvConfig = MISSING
    algo: AlgoConfig = MISSING
    method: MethodConfig = MISSING  # a torchrl_lb.trainer.methods.Method
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    buffer: BufferConfig = field(default_factory=BufferConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    compile: CompileConfig = field(default_factory=CompileConfig)
    seed: int = knob(0, COUNT)
    total_frames: int = knob(20_000, POSITIVE_INT)
    progress_bar: bool = True
    # torch's intra-op threads (null: torch's default, all cores). Use 1 when several runs share the machine
    # (a parallel sweep): two 2-thread runs on 2 cores train about 10x slower than two 1-thread runs.
    num_threads: Optional[int] = knob(None, Range(1, integer=True, nullable=True))
    # Resume the run in this directory from its latest checkpoint (same config). Only a trusted directory: what
    # is checked, and what is not, is in torchrl_lb/trainer/checkpoint.py.
    resume: Optional[str] = None
    # Where the run writes its logs, config and checkpoints: Hydra's output directory.
    run_dir: str = "${hydra:runtime.output_dir}"


ALGORITHM_CONFIGS = {
    config.name: config
    for config in (DQNConfig, DiscreteSACConfig, DDPGConfig, TD3Config, SACConfig, REDQConfig, CrossQConfig)
}


def algorithm_type(algo: Any) -> type[AlgoConfig]:
    """The dataclass of a composed ``algo`` node, by its ``name``: its class attributes say what the algorithm
    can do (``algorithm_type(cfg.algo).critics_readable``)."""
    if algo.name not in ALGORITHM_CONFIGS:
        raise ValueError(f"Unknown algorithm {algo.name!r}; known: {sorted(ALGORITHM_CONFIGS)}.")
    return ALGORITHM_CONFIGS[algo.name]
