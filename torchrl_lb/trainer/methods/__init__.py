"""The methods a run can use (``method=<name>``), one object each: what it stores, how it samples, what it
changes in the loss.

The paper's methods bound the target (``lb_dr``, ``lb_gd``, ``lb_dr_gd``, next to the baselines ``none`` and
``her``); the related methods of its Appendix A.5 and Section 4.2 are baselines built from TorchRL's pieces
where they exist (``nstep``, ``nstep_lb_dr``, ``td_lambda``, ``retrace``, ``opt_tight``, ``q_lb``).
"""

from omegaconf import DictConfig, OmegaConf
from torchrl.data import TensorDictReplayBuffer
from torchrl.objectives import LossModule

from torchrl_lb import lower_bound
from torchrl_lb.trainer.config import EnvConfig

from torchrl_lb.trainer.methods.base import ExtraLoss, Method, end_episodes, make_storage
from torchrl_lb.trainer.methods.bounds import (
    LBDRGD,
    LBGD,
    HER,
    NStep,
    NStepLBDR,
    LBDR,
)
from torchrl_lb.trainer.methods.related import (
    STEP_COUNT_KEY,
    TRAJ_KEY,
    OptTight,
    Retrace,
    TDLambda,
    QLB,
    sequence_sampler,
)

__all__ = [
    "Method",
    "METHODS",
    "ExtraLoss",
    "make_method",
    "attach_bounds",
    "make_storage",
    "end_episodes",
    "sequence_sampler",
    "TRAJ_KEY",
    "STEP_COUNT_KEY",
]

#: name -> the method's class (its fields are its config, registered as ``method/<name>``)
METHODS: dict[str, type[Method]] = {
    method.name: method
    for method in (
        Method,
        LBDR,
        HER,
        LBGD,
        LBDRGD,
        NStep,
        NStepLBDR,
        TDLambda,
        Retrace,
        OptTight,
        QLB,
    )
}


def make_method(cfg: DictConfig) -> Method:
    """The method object of a composed config (``cfg.method``, an entry of the ``method`` group)."""
    name = cfg.method.name
    if name not in METHODS:
        raise ValueError(f"Unknown method {name!r}; known: {sorted(METHODS)}.")
    method = OmegaConf.to_object(cfg.method)
    if not isinstance(method, METHODS[name]):  # composed without the schema: build it from the keys
        method = METHODS[name](**method)
    return method


def attach_bounds(method: Method, loss: LossModule, rb: TensorDictReplayBuffer, gamma: float, env: EnvConfig) -> None:
    """The training script's two lines of lower bounding, for scripts that build its objects another way (the
    benchmarks, the tests): ``method``'s return-to-go attached to ``rb``, and ``loss``'s target bounded."""
    return_to_go = method.return_to_go(gamma, env)
    if return_to_go is not None:
        return_to_go.attach(rb)
    if method.bounds_target:
        lower_bound(loss, rb, alpha=method.alpha)
