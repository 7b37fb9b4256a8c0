"""Conversions that never raise a lower bound: rounding toward ``-inf`` wherever a dtype cannot hold a value."""

from __future__ import annotations

import torch

__all__ = ["round_down_to"]


def round_down_to(bound: torch.Tensor, dtype: torch.dtype) -> torch.Tensor:
    """``bound`` in ``dtype``, stepped toward ``-inf`` where the conversion rounded up, so that a bound never
    rises (any pair of floating dtypes: float16 and bfloat16 have the same width but neither holds the other)."""
    narrow = bound.to(dtype)
    if bound.dtype == dtype or (dtype == torch.float64 and bound.is_floating_point()):
        return narrow  # float64 holds every value of the narrower floating dtypes exactly
    too_high = narrow.to(torch.float64) > bound.to(torch.float64)  # exact comparison of the two values
    return torch.where(too_high, torch.nextafter(narrow, torch.full_like(narrow, -torch.inf)), narrow)
