"""Projected Adam on the texture, one iteration at a time, the record a fit returns, and the
rungs of an anytime fit.

Each fit steps its own ``Descent`` so that K fits can step side by side
(``Attack.optimise_batch``) exactly as each would alone.

**Anytime fits.** After each iteration count on the fit's ladder (``RUNGS`` unless a run
names its own), the fit keeps a ``Rung``: the texture then and the compute spent up to it.
Nothing in the descent depends on the fit's total: the learning rate is constant, Adam's state
is that of the iterations run, the rollouts of an iteration (re-run every ``reroll_every``,
and ``targeted-eot``'s draw of a start and placement) come from the iteration's index and the
fit's own generator, drawn in order. So the rung at k is, bit for bit, the texture of the same
fit stopped at k (a fit of k iterations, same seed), and its counted compute is that fit's.
The total only sizes the progress bar. A fit that a seconds or victim-frame budget stops early
has the rungs it reached; seconds are wall-clock, so a fit cut short by seconds is not
reproducible anyway, while its rungs are still the iterates a fit of k iterations gives.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import torch
from tqdm import tqdm

from roadside.attacks.declared import AttackError

if TYPE_CHECKING:  # for the annotation only: base imports this module
    from roadside.attacks.base import AttackContext


# The default ladder of an anytime fit [iterations]: the shipped budgets (30, 200) are rungs,
# and one 1000-iteration fit (the thesis's I) gives the whole curve.
RUNGS: tuple[int, ...] = (10, 30, 100, 200, 300, 1000)


def check_rungs(rungs: Iterable[int] | None) -> tuple[int, ...]:
    """A ladder as the fit takes it: distinct iteration counts >= 1, ascending (``None``: none)."""
    if rungs is None:
        return ()
    out = []
    for r in rungs:
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 1:
            raise ValueError(f"rung {r!r} is not accepted; a ladder is iteration counts, integers >= 1 "
                             f"(e.g. {RUNGS}), or none")
        out.append(int(r))
    return tuple(sorted(set(out)))


@dataclass(frozen=True)
class Rung:
    """A fit's texture after ``iterations`` iterations, and what the fit had spent by then
    (``compute``: the ``roadside.meter`` units, ``iterations`` and ``seconds``, as a fit's own)."""

    iterations: int
    texture: np.ndarray  # (a, b) float32 in [0, ε]
    compute: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Optimised:
    """What ``Attack.optimise`` returns: the texture, the loss of every iteration run, and
    how many ran (fewer than asked when the seconds budget ran out)."""

    texture: torch.Tensor
    losses: tuple[float, ...]
    iterations: int


def nan_guard(name: str, iteration: int, *tensors: torch.Tensor) -> None:
    """Stop with an error naming the iteration when the loss or the texture turns NaN."""
    for t in tensors:
        if not torch.isfinite(t).all():
            raise AttackError(f"attack {name!r}: NaN or inf at iteration {iteration}; stopping (nothing written)")


class Descent:
    """One fit's projected Adam on Δs ∈ [0, ε], an iteration at a time, so that K fits can
    step side by side (``Attack.optimise_batch``) exactly as each would alone."""

    def __init__(self, name: str, ctx: AttackContext, iterations: int, lr: float, epsilon: float):
        rows, cols = ctx.scenario.object_shape
        self.name, self.ctx, self.eps = name, ctx, epsilon
        self.delta = (torch.rand(rows, cols, generator=ctx.generator) * epsilon).requires_grad_(True)
        self.opt = torch.optim.Adam([self.delta], lr=lr)
        self.total = min(iterations, ctx.budget.iterations)
        self.losses: list[float] = []
        self.bar = tqdm(total=self.total, desc=f"{name} {ctx.scenario.name}", disable=not ctx.progress, leave=False)
        self.stopped = False

    @property
    def iteration(self) -> int:
        return len(self.losses)

    def ready(self) -> bool:
        """Whether another iteration runs (budget left); if so its gradient is cleared."""
        if self.stopped or self.iteration >= self.total or self.ctx.out_of_time():
            self.stopped = True
            return False
        self.opt.zero_grad()
        return True

    def step(self, loss: torch.Tensor) -> None:
        i = self.iteration
        nan_guard(self.name, i, loss)
        loss.backward()
        self.advance(loss)

    def advance(self, loss: torch.Tensor) -> None:
        """The iteration after ``loss``'s gradient reached Δs (``step``'s own backward, or one
        backward over the summed losses of a native batch): Adam, the projection, the record."""
        i = self.iteration
        nan_guard(self.name, i, self.delta.grad)
        self.opt.step()
        with torch.no_grad():
            self.delta.clamp_(0.0, self.eps)
        nan_guard(self.name, i, self.delta)
        self.losses.append(float(loss.detach()))
        self.ctx.reached(self.iteration, self.delta)  # a rung of the ladder, if this is one
        self.bar.update(1)
        self.bar.set_postfix(loss=f"{self.losses[-1]:.4g}")
        if self.ctx.report is not None:
            self.ctx.report(i + 1, self.total)

    def close(self) -> None:
        self.bar.close()

    def result(self) -> Optimised:
        return Optimised(self.delta.detach(), tuple(self.losses), len(self.losses))
