"""What an attack declares and what it may spend: its hyper-parameters with their ranges, the
budget of one fit, and the limits an entry records when a run cut that budget short."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np


class AttackError(RuntimeError):
    """An attack stopped: NaN, an exhausted budget with nothing to return, a bad texture."""


@dataclass(frozen=True)
class HyperParameter:
    """A declared hyper-parameter: its default and the closed range of accepted values."""

    default: float | int
    low: float | int | None = None
    high: float | int | None = None
    low_open: bool = False  # ``True``: the low end itself is excluded, as ε > 0
    integer: bool = False
    doc: str = ""

    def check(self, name: str, value: Any) -> float | int:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(f"hyper-parameter {name}={value!r} must be a number ({self.describe()})")
        if self.integer and float(value) != int(value):
            raise ValueError(f"hyper-parameter {name}={value!r} must be an integer ({self.describe()})")
        v = int(value) if self.integer else float(value)
        if not math.isfinite(v):
            raise ValueError(f"hyper-parameter {name}={value!r} must be finite ({self.describe()})")
        too_low = self.low is not None and (v <= self.low if self.low_open else v < self.low)
        if too_low or (self.high is not None and v > self.high):
            raise ValueError(f"hyper-parameter {name}={value!r} is out of range; accepted: {self.describe()}")
        return v

    def describe(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low}"
        hi = "inf" if self.high is None else f"{self.high}"
        return f"{'(' if self.low_open else '['}{lo}, {hi}]{' integer' if self.integer else ''}"


@dataclass(frozen=True)
class Budget:
    """What an attack may spend: optimisation iterations, wall-clock seconds and victim
    frames (forward passes, counted by the context), whichever runs out first."""

    iterations: int = 1000
    seconds: float = math.inf
    victim_frames: float = math.inf

    def __post_init__(self):
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, (int, np.integer)) or self.iterations < 1:
            raise ValueError(f"budget iterations={self.iterations!r} is not accepted; expected an integer >= 1")
        for name in ("seconds", "victim_frames"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) or not value > 0:
                raise ValueError(f"budget {name}={value!r} is not accepted; expected a number > 0")


@dataclass(frozen=True)
class Limits:
    """The limits that cut an attack's compute short of its own defaults: what an entry records
    as its ``budget`` (``None`` where not cut), carried as this one object from the command
    line (``Cell``) to the entry, the tables and ``verify --refit``, never as text parsed back.
    ``iterations`` is set only below the attack's own ``iterations``."""

    iterations: int | None = None
    seconds: float | None = None
    victim_frames: float | None = None

    FIELDS = ("iterations", "seconds", "victim_frames")

    def __post_init__(self):
        for name in self.FIELDS:
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                                  or not v > 0):
                raise ValueError(f"budget {name}={v!r} is not accepted; expected a number > 0 (or none)")

    @classmethod
    def from_record(cls, record: dict | None) -> Limits:
        """From an entry's ``budget`` (``None``: the attack's full budget)."""
        record = record or {}
        unknown = sorted(set(record) - set(cls.FIELDS))
        if unknown:
            raise ValueError(f"budget {unknown} is not accepted; known: {', '.join(cls.FIELDS)}")
        return cls(**{k: (int(v) if k == "iterations" else v) for k, v in record.items()})

    def to_record(self) -> dict | None:
        out = {k: getattr(self, k) for k in self.FIELDS if getattr(self, k) is not None}
        return out or None

    @property
    def full(self) -> bool:
        return self.to_record() is None

    @property
    def text(self) -> str:
        """``full`` or ``iterations=30, seconds=60``: how the tables print it."""
        return ", ".join(f"{k}={v:g}" for k, v in sorted((self.to_record() or {}).items())) or "full"

    @property
    def order(self) -> float:
        """Tables in reading order: the full budget first, then the largest iteration budget."""
        return float("-inf") if self.full else -float(self.iterations or 0)

    def budget(self, default_iterations: int) -> Budget:
        """What the attack may spend under these limits."""
        return Budget(iterations=int(self.iterations or default_iterations),
                      seconds=math.inf if self.seconds is None else self.seconds,
                      victim_frames=math.inf if self.victim_frames is None else self.victim_frames)
