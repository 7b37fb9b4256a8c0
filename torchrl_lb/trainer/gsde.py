"""Generalized state-dependent exploration (gSDE; Raffin et al., 2022) for the SAC family, as SB3's SAC has it.

The action noise is ``(std * eps) @ z``: a random matrix ``eps``, held for many steps, applied to the actor's last
hidden features ``z``. The same state then gets the same push for as long as ``eps`` is held, so the car on
MountainCarContinuous drives the same way for a whole swing, where independent noise each step cancels out.

Two parts share one ``log_std`` parameter:

- :class:`GSDEHead` gives the actor's ``loc`` and the state-dependent ``scale`` (``sqrt(z^2 @ std^2)``), the
  Gaussian a gSDE action is drawn from, for a TorchRL ``ProbabilisticActor(TanhNormal)``. The losses use that
  actor unchanged: they draw independently per row from the same per-state distribution (SB3 draws one matrix per
  minibatch; the marginal is the same).
- :class:`GSDEExploration` acts while collecting: ``loc + (std * eps) @ z``, squashed onto the action box by
  TorchRL's ``TanhModule`` (the map TanhNormal uses), with ``eps``
  carried in the tensordict (like TorchRL's Ornstein-Uhlenbeck module carries its process) and drawn again at each
  episode start (``is_init``) and every ``resample_every`` steps of an episode (SB3: at each rollout start).

TorchRL's ``gSDEModule`` is not used: it redraws only when the whole batch's noise is zero (not per env), feeds
the noise from the observation rather than the features, and starts its learned sigma at 0.69 whatever
``sigma_init`` says.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.envs.utils import ExplorationType, exploration_type

__all__ = ["GSDEHead", "GSDEExploration", "LATENT_KEY", "NOISE_KEY", "NOISY_LOC_KEY"]

LATENT_KEY = "_gsde_latent"  # private: collectors do not store it
NOISE_KEY = "_gsde_eps"
NOISY_LOC_KEY = "_gsde_noisy_loc"  # loc + noise, before TorchRL's TanhModule maps it onto the action box


class GSDEHead(nn.Module):
    """Features ``z`` -> (``loc``, ``scale``): ``loc`` a linear map of ``z`` clipped to +-``clip_mean``
    (SB3), ``scale = sqrt(z.detach()^2 @ std^2 + 1e-6)`` (SB3 does not learn the features through the
    noise by default), ``std`` from ``log_std`` as :meth:`std` says."""

    def __init__(
        self, latent_dim: int, action_dim: int, log_std_init: float = -3.67, clip_mean: float = 2.0, expln: bool = False
    ) -> None:
        super().__init__()
        self.mu = nn.Linear(latent_dim, action_dim)
        self.log_std = nn.Parameter(torch.full((latent_dim, action_dim), float(log_std_init)))
        self.clip_mean, self.expln = clip_mean, expln

    def std(self) -> torch.Tensor:
        """``exp(log_std)``; with ``expln`` (SB3's ``use_expln``), ``exp`` where ``log_std <= 0`` and
        ``log1p(log_std) + 1`` above, so that a growing ``log_std`` raises the noise slowly."""
        if not self.expln:
            return self.log_std.exp()
        above = self.log_std > 0
        return torch.where(above, torch.log1p(self.log_std.clamp(min=0) + 1e-6) + 1.0, self.log_std.clamp(max=0).exp())

    def forward(self, latent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc = self.mu(latent).clamp(-self.clip_mean, self.clip_mean)
        variance = latent.detach().square() @ self.std().square()
        return loc, (variance + 1e-6).sqrt()


class GSDEExploration(TensorDictModuleBase):
    """Writes ``loc + (std * eps) @ z`` (for a TorchRL ``TanhModule`` to map onto the action box) and the ``eps``
    it used; ``eps`` (``[latent_dim, action_dim]`` per env, standard normal) is drawn again where an episode starts
    and every ``resample_every`` steps of an episode (0: at episode starts only). Like TorchRL's noise modules it
    adds noise only under the RANDOM exploration type (a collector's) or none set."""

    def __init__(self, head: GSDEHead, resample_every: int = 0) -> None:
        super().__init__()
        self.head, self.resample_every = head, resample_every
        self.in_keys = ["loc", LATENT_KEY, "is_init", "step_count"]
        self.out_keys = [NOISY_LOC_KEY, NOISE_KEY]

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        loc, latent = tensordict["loc"], tensordict[LATENT_KEY].detach()
        fresh = torch.randn(*loc.shape[:-1], *self.head.log_std.shape, dtype=loc.dtype, device=loc.device)
        eps = tensordict.get(NOISE_KEY, None)
        if eps is None:
            eps = fresh
        else:
            redraw = tensordict["is_init"].reshape(loc.shape[:-1])
            if self.resample_every:
                redraw = redraw | (tensordict["step_count"].reshape(loc.shape[:-1]) % self.resample_every == 0)
            eps = torch.where(redraw[..., None, None], fresh, eps)
        noise = (latent.unsqueeze(-2) @ (self.head.std() * eps).detach()).squeeze(-2)
        if exploration_type() not in (ExplorationType.RANDOM, None):  # as TorchRL's noise modules: none outside
            noise = torch.zeros_like(noise)
        tensordict.set(NOISY_LOC_KEY, loc + noise)
        tensordict.set(NOISE_KEY, eps)
        return tensordict
