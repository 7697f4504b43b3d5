"""Counting the work an attack does: env steps, victim frames (forward, and backward through
the victim), world-model frames (forward, and those backpropagated through).

The counting points call ``count(name, n)``; it adds to every meter opened with
``metering()`` in this context (an attack's fit opens one; nested meters all count), and
costs nothing when none is open. Fits batched together keep a meter each: a fit's own work
runs inside ``metering_into(its meter)``, and work shared by the batch (one victim pass for
K rollouts) runs ``unmetered()`` and is attributed to each fit afterwards. Like ``roadside.files`` it imports nothing of
``roadside``, so every folder may count.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

# A unit added later is absent, not zero, from what was counted before it (an entry's compute):
# readers take a missing key as "not counted" (world_model_backward_frames: counted since #29).
UNITS = ("env_steps", "victim_frames", "victim_backward_frames", "world_model_frames",
         "world_model_backward_frames")
_METERS: ContextVar[tuple[Counter, ...]] = ContextVar("roadside_meters", default=())


def count(name: str, n: int = 1) -> None:
    for meter in _METERS.get():
        meter[name] += int(n)


@contextmanager
def metering() -> Iterator[Counter]:
    """A fresh ``Counter`` of everything counted inside the block."""
    with metering_into(new_meter()) as meter:
        yield meter


def new_meter() -> Counter:
    """A ``Counter`` with every unit at zero."""
    return Counter({u: 0 for u in UNITS})


@contextmanager
def metering_into(meter: Counter) -> Iterator[Counter]:
    """Count the block into an existing ``meter`` too (one fit of a batch resuming its own)."""
    token = _METERS.set((*_METERS.get(), meter))
    try:
        yield meter
    finally:
        _METERS.reset(token)


@contextmanager
def unmetered() -> Iterator[None]:
    """Count nothing in the block: shared work, attributed to its owners by the caller."""
    token = _METERS.set(())
    try:
        yield
    finally:
        _METERS.reset(token)
