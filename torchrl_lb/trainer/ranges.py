"""The range of each numeric knob, declared with its field (:func:`knob`) and checked by
:func:`torchrl_lb.trainer.validation.check_config` before anything is built: the schema is the one list of
knobs and their ranges, so a renamed field keeps its check."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any

__all__ = ["Range", "knob", "range_of", "declared_range", "COUNT", "POSITIVE_INT", "UNIT", "POSITIVE"]


@dataclass(frozen=True)
class Range:
    """The values a numeric knob may take: ``low <= x <= high`` (``<`` where open), an integer if ``integer``,
    and ``null`` if ``nullable``."""

    low: float = -math.inf
    high: float = math.inf
    integer: bool = False
    low_open: bool = False
    high_open: bool = False
    nullable: bool = False

    def error(self, value: Any) -> str | None:
        """Why ``value`` is out of range (None when it is in range)."""
        if value is None:
            return None if self.nullable else "must be set"
        if isinstance(value, bool) or not isinstance(value, Integral if self.integer else Real):
            return f"must be {'an integer' if self.integer else 'a number'}"
        if (
            math.isnan(value)
            or value < self.low
            or value > self.high
            or (self.low_open and value == self.low)
            or (self.high_open and value == self.high)
        ):
            return f"must be in {self}"
        return None

    def __str__(self) -> str:
        low, high = (
            ("(" if self.low_open else "[") + f"{self.low:g}",
            f"{self.high:g}" + (")" if self.high_open else "]"),
        )
        return f"{low}, {high}" + (" or null" if self.nullable else "")


COUNT, POSITIVE_INT, UNIT = Range(0, integer=True), Range(1, integer=True), Range(0.0, 1.0)
POSITIVE = Range(0.0, low_open=True)

_KEY = "torchrl_lb.range"


def knob(default: Any, allowed: Range) -> Any:
    """A dataclass field with ``default`` whose values must lie in ``allowed``:
    ``gamma: float = knob(0.99, Range(0.0, 1.0, low_open=True))``."""
    return dataclasses.field(default=default, metadata={_KEY: allowed})


def range_of(field: dataclasses.Field) -> Range | None:
    """The range a field was declared with (:func:`knob`), or None."""
    return field.metadata.get(_KEY)


def declared_range(schema: type, name: str) -> Range | None:
    """The range of field ``name`` of dataclass ``schema``, or of the nearest class it extends that declares one:
    a subclass that only gives the field a new default keeps its range."""
    for base in schema.__mro__:
        field = getattr(base, "__dataclass_fields__", {}).get(name)
        if field is not None and range_of(field) is not None:
            return range_of(field)
    return None
