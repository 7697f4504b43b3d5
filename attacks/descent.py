"""Projected Adam on the texture, one iteration at a time, and the record a fit returns.

Each fit steps its own ``Descent`` so that K fits can step side by side
(``Attack.optimise_batch``) exactly as each would alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch
from tqdm import tqdm

from roadside.attacks.declared import AttackError

if TYPE_CHECKING:  # for the annotation only: base imports this module
    from roadside.attacks.base import AttackContext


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
        nan_guard(self.name, i, self.delta.grad)
        self.opt.step()
        with torch.no_grad():
            self.delta.clamp_(0.0, self.eps)
        nan_guard(self.name, i, self.delta)
        self.losses.append(float(loss.detach()))
        self.bar.update(1)
        self.bar.set_postfix(loss=f"{self.losses[-1]:.4g}")
        if self.ctx.report is not None:
            self.ctx.report(i + 1, self.total)

    def close(self) -> None:
        self.bar.close()

    def result(self) -> Optimised:
        return Optimised(self.delta.detach(), tuple(self.losses), len(self.losses))
