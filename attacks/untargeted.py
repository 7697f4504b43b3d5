"""``untargeted``: push the victim's actions off their clean values over the window.

Maximises Σ_{t<T} ‖π(s_m,t) − π(s_t)‖² in closed loop — the action-deviation objective of
the untargeted physical attacks the thesis contrasts itself with — where s_m,t and s_t are
the same frame with and without the object. No world model. ‖Δs‖∞ ≤ ε, Adam.

Example::

    get_attack("untargeted", iterations=200).run(get_scenario("straight"), victim).texture
"""

from __future__ import annotations

import torch

from roadside.attacks.base import Attack, AttackContext, HyperParameter
from roadside.attacks.registry import register_attack
from roadside.attacks.window import WindowEnv, attacked_stacks, rollout


@register_attack
class Untargeted(Attack):
    name = "untargeted"
    targeted = False
    hyperparameters = {
        "lr": HyperParameter(0.005, 0.0, 1.0, low_open=True, doc="Adam learning rate"),
        "iterations": HyperParameter(1000, 1, None, integer=True, doc="optimisation iterations"),
    }

    def fit(self, ctx: AttackContext):
        start = WindowEnv(ctx.scenario)

        def loss(i: int, delta: torch.Tensor) -> torch.Tensor:
            roll = rollout(start, ctx.victim, delta.detach().numpy(), ctx.window)
            with torch.no_grad():
                clean = ctx.victim(attacked_stacks(roll, None))
            return -((ctx.victim(attacked_stacks(roll, delta)) - clean) ** 2).sum()  # minus the deviation

        return self.optimise(ctx, loss, int(self.params["iterations"]), float(self.params["lr"]))
