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
from typing import Any, Dict, List, Optional

from omegaconf import MISSING

__all__ = [
    "TrainConfig", "EnvConfig", "AlgoConfig", "DQNConfig", "DiscreteSACConfig", "DDPGConfig", "TD3Config",
    "SACConfig", "CollectorConfig", "LoggerConfig", "BufferConfig", "CheckpointConfig", "EvalConfig",
]


@dataclass
class EnvConfig:
    """A task: a gymnasium id, built through TorchRL's ``GymWrapper`` (``kind: gym``; ``kind: minatar`` with
    MinAtar's frames channel-first) or TorchRL's Atari pipeline (``kind: atari``)."""

    name: str = MISSING
    kind: str = "gym"  # gym, minatar or atari
    gym_module: Optional[str] = None  # imported first, to register the id (gymnasium_robotics)
    # Extra gymnasium.make arguments (a Pioneer backend); add one with `+env.make_kwargs.<name>=<value>`.
    make_kwargs: Dict[str, Any] = field(default_factory=dict)
    max_episode_steps: Optional[int] = None  # null: the id's own time limit
    reward_threshold: Optional[float] = None  # the return that counts as solved (the report's threshold)
    # The smallest reward per step: bounds the tail of a truncated episode (lb_dr); null: unknown, no bound.
    reward_floor: Optional[float] = None
    goal_env: bool = False  # goal-conditioned (observation, achieved_goal, desired_goal)
    episodic: bool = False  # a goal env terminates at success (EpisodicGoalWrapper)
    info_keys: List[str] = field(default_factory=list)  # entries of gym's info dict to expose (is_success)
    stochastic: bool = False  # declare the transitions random (lb_dr is then refused)
    # The termination that ends the TD target, if not the env's own (Atari: end-of-life).
    terminated_key: Optional[str] = None
    frame_skip: int = 4  # Atari
    clip_rewards: bool = False  # Atari: training rewards clipped to [-1, 1]
    # Atari: null keeps the id's own (0 for *NoFrameskip-v4; ALE/*-v5 ids default to 0.25, which lb_dr refuses)
    repeat_action_probability: Optional[float] = None


@dataclass
class AlgoConfig:
    """What every algorithm has: discount, optimiser, networks, buffer and the replay ratio."""

    name: str = MISSING
    gamma: float = 0.99
    lr: float = 1.0e-3
    lr_end: Optional[float] = None  # anneal lr linearly to this over total_frames (SB3's linear schedule); null: constant
    optimizer: str = "adam"  # adam, or rmsprop (PyTorch's, centred: MinAtar's reference DQN)
    adam_eps: float = 1.0e-7
    adam_beta1: float = 0.9  # Adam's first-moment decay (CrossQ's paper and SB3's CrossQ: 0.5)
    rmsprop_alpha: float = 0.95  # the squared gradient's decay
    rmsprop_eps: float = 0.01
    rmsprop_momentum: float = 0.95
    rmsprop_centered: bool = True
    hidden: List[int] = field(default_factory=lambda: [64, 64])  # MLP widths
    batch_size: int = 128
    buffer_size: int = 100_000
    frames_per_batch: int = 100  # collected between two rounds of updates
    init_random_frames: int = 1000  # uniformly random actions first; no update before
    updates_per_batch: int = 25
    # The critic's TD error loss: l2, smooth_l1 (Huber) or l1. Each algorithm's default is its TorchRL loss's
    # (l2 for DQN and DDPG, smooth_l1 for TD3 and the SAC family); the paper's is l2 (Eq. 3).
    loss_function: str = "l2"
    max_grad_norm: Optional[float] = None  # clip the gradient's global norm before each step (SB3's DQN: 10)
    # Clamp the TD target to [low, high], the range the values lie in (ClippedTDEstimator): HER's DDPG clamps to
    # [-1 / (1 - gamma), 0] for -1/0 rewards (its clip_return). null: no clamp. Bounds apply to the clamped target.
    target_range: Optional[List[float]] = None
    target_update_every: int = 1  # soft target update every this many gradient updates (HER's DDPG: 40)
    # The actor's terms (its loss, the entropy temperature's, an action penalty) join every this many updates; the
    # critics' join every update (TD3's and CrossQ's policy delay). 1: every update. Algorithms with an actor only.
    policy_delay: int = 1
    # Normalise observation (and goal) with running statistics, clipped to +-obs_norm_clip (HER's DDPG).
    obs_norm: bool = False
    obs_norm_clip: float = 5.0
    # The torso on observations: null picks nature_cnn for stacked Atari frames and mlp otherwise; minatar_cnn is
    # MinAtar's reference network (one 3x3 conv of 16 filters, then cnn_hidden units) on channel-first frames.
    network: Optional[str] = None
    cnn_hidden: int = 512  # width of the convolutional torso's last hidden layer (MinAtar's reference: 128)


@dataclass
class DQNConfig(AlgoConfig):
    """TorchRL's ``DQNLoss``, hard target copies and epsilon-greedy exploration."""

    name: str = "dqn"
    double_dqn: bool = True
    target_update_interval: int = 250  # updates between hard target copies
    eps_init: float = 1.0
    eps_end: float = 0.05
    eps_anneal_frames: int = 10_000


@dataclass
class DiscreteSACConfig(AlgoConfig):
    """TorchRL's ``DiscreteSACLoss`` with two critics and soft target updates."""

    name: str = "discrete_sac"
    loss_function: str = "smooth_l1"
    tau: float = 0.05
    target_entropy_weight: float = 0.2
    # e.g. 0.1: the target entropy of 0.9 on one action and 0.1 spread over the others (the paper's Atari SAC)
    target_entropy_spread: Optional[float] = None


@dataclass
class DDPGConfig(AlgoConfig):
    """TorchRL's ``DDPGLoss``: a deterministic tanh actor with annealed Gaussian action noise."""

    name: str = "ddpg"
    tau: float = 0.05
    # Action noise: "gaussian" (independent each step; sigma is its std) or "ou" (TorchRL's Ornstein-Uhlenbeck
    # process, theta 0.15, dt 0.01, reset at each episode start; sigma is the process's sigma, as in SB3's
    # OrnsteinUhlenbeckActionNoise): correlated in time, it drives a car up a hill where independent noise cancels.
    noise: str = "gaussian"
    sigma_init: float = 0.5
    sigma_end: float = 0.1
    sigma_anneal_frames: int = 20_000
    random_eps: float = 0.0  # share of uniformly random actions while collecting (HER's DDPG: 0.3)
    action_l2: float = 0.0  # actor penalty weight on mean((a / a_max)^2) (HER's DDPG: 0.05)


@dataclass
class TD3Config(DDPGConfig):
    """TorchRL's ``TD3Loss``: two critics and a min target (the paper: no target-policy noise by default)."""

    name: str = "td3"
    loss_function: str = "smooth_l1"
    policy_noise: float = 0.0
    noise_clip: float = 0.5


@dataclass
class SACConfig(AlgoConfig):
    """TorchRL's ``SACLoss`` with a tanh-Gaussian actor and two critics."""

    name: str = "sac"
    loss_function: str = "smooth_l1"
    tau: float = 0.05
    alpha_init: float = 1.0
    fixed_alpha: bool = False
    # Collection noise: "independent" (a fresh draw from the actor's Gaussian each step) or "gsde" (SB3's
    # state-dependent exploration, torchrl_lb.trainer.gsde: a noise matrix held over many steps, applied to the
    # actor's last hidden features; its std starts at exp(gsde_log_std_init) and is learned).
    exploration: str = "independent"
    gsde_log_std_init: float = -3.67  # the RL Zoo's SAC on MountainCarContinuous
    gsde_resample_every: int = 0  # steps of an episode between noise draws; 0: at episode starts only
    # std = exp(log_std) (false) or SB3's expln (true: exp below 0, log1p(log_std) + 1 above, so it grows slowly)
    gsde_expln: bool = False


@dataclass
class REDQConfig(SACConfig):
    """TorchRL's ``REDQLoss``: SAC with an ensemble of critics, each target the min over a random subset."""

    name: str = "redq"
    tau: float = 0.005
    num_qvalue_nets: int = 10
    sub_sample_len: int = 2  # critics in the target's min


@dataclass
class CrossQConfig(SACConfig):
    """TorchRL's ``CrossQLoss``: SAC without target networks (so ``tau`` and ``target_update_every`` do nothing),
    Batch Renormalization in the critics, which see (s, a) and (s', a') in one batch."""

    name: str = "crossq"
    batch_renorm_momentum: float = 0.01
    batch_renorm_warmup: int = 10_000  # updates before the renormalisation corrections are switched on
    batch_renorm_eps: float = 1.0e-5  # added to the variance (TorchRL's default; SB3's CrossQ: 1e-3)


@dataclass
class CollectorConfig:
    """TorchRL's collectors: ``single`` (this process; ``num_envs > 1`` in a SerialEnv), ``multi_sync`` and
    ``multi_async`` (``num_workers`` processes; async batches interleave and are not bit-reproducible), ``ray``
    (remote collectors, trajectory ids made unique across workers; ``pip install -e ".[ray]"``)."""

    kind: str = "single"
    num_envs: int = 1
    num_workers: int = 2  # multi_sync, multi_async and ray
    sync: bool = False  # ray
    ray_init: Dict[str, Any] = field(default_factory=dict)  # ray.init arguments (e.g. address)


@dataclass
class LoggerConfig:
    """TorchRL's loggers: ``csv`` (one CSV per scalar under ``<run dir>/<experiment>/scalars/``), ``tensorboard``,
    ``wandb`` (offline unless ``kwargs.wandb_kwargs.offline=false``) or ``mlflow`` (a file store in the run
    directory unless ``tracking_uri`` names a server or database)."""

    kind: str = "csv"
    experiment: str = "logs"
    tracking_uri: Optional[str] = None  # mlflow
    kwargs: Dict[str, Any] = field(default_factory=dict)  # passed on to the logger (wandb_kwargs, mlflow_kwargs)


@dataclass
class BufferConfig:
    storage: str = "tensor"  # tensor (in memory) or memmap (files under scratch_dir: Atari's 1M frames on disk)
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

    every_frames: int = 10_000  # 0 disables checkpoints
    keep: int = 2  # how many of the latest are kept; may change on resume
    reset_envs: bool = False  # every save also starts new episodes, as a resume does (exact resumes, cut episodes)


@dataclass
class EvalConfig:
    every_frames: int = 2000
    episodes: int = 5
    max_steps: int = 1000
    policy: str = "deterministic"  # or epsilon: a share `epsilon` of the actions random (Atari's 5%)
    epsilon: float = 0.05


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
class TrainConfig:
    """One run: the task, the algorithm, the method, and how it is collected, stored, evaluated and logged."""

    env: EnvConfig = MISSING
    algo: AlgoConfig = MISSING
    method: Any = MISSING  # a torchrl_lb.trainer.methods.Method
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    buffer: BufferConfig = field(default_factory=BufferConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    compile: CompileConfig = field(default_factory=CompileConfig)
    seed: int = 0
    total_frames: int = 20_000
    progress_bar: bool = True
    # torch's intra-op threads (null: torch's default, all cores). Use 1 when several runs share the machine
    # (a parallel sweep): two 2-thread runs on 2 cores train about 10x slower than two 1-thread runs.
    num_threads: Optional[int] = None
    # Resume the run in this directory from its latest checkpoint (same config). Only a trusted directory: what
    # is checked, and what is not, is in torchrl_lb/trainer/checkpoint.py.
    resume: Optional[str] = None
    # Where the run writes its logs, config and checkpoints: Hydra's output directory.
    run_dir: str = "${hydra:runtime.output_dir}"


ALGORITHM_CONFIGS = {config.name: config for config in
                     (DQNConfig, DiscreteSACConfig, DDPGConfig, TD3Config, SACConfig, REDQConfig, CrossQConfig)}
LOGGERS = ("csv", "tensorboard", "wandb", "mlflow")
COLLECTORS = ("single", "multi_sync", "multi_async", "ray")
