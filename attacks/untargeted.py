"""``untargeted``: push the victim's actions off their clean values over the window.

Maximises Σ_{t<T} ‖π(s_m,t) − π(s_t)‖² in closed loop — the action-deviation objective of
the untargeted physical attacks the thesis contrasts itself with — where s_m,t and s_t are
the same frame with and without the object. No world model. ‖Δs‖∞ ≤ ε, Adam.

Example::

    get_attack("untargeted", iterations=200).run(get_scenario("straight"), victim).texture
"""

from __future__ import annotations

import torch
from tqdm import tqdm

from roadside.attacks.base import Attack, AttackContext, HyperParameter, nan_guard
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
        iterations = min(int(self.params["iterations"]), ctx.budget.iterations)
        rows, cols = ctx.scenario.object_shape
        eps = self.epsilon
        delta = (torch.rand(rows, cols, generator=ctx.generator) * eps).requires_grad_(True)
        opt = torch.optim.Adam([delta], lr=float(self.params["lr"]))
        start = WindowEnv(ctx.scenario)
        self.losses = []
        bar = tqdm(range(iterations), desc=f"{self.name} {ctx.scenario.name}", disable=not ctx.progress, leave=False)
        for i in bar:
            if ctx.out_of_time():
                break
            roll = rollout(start, ctx.victim, delta.detach().numpy(), ctx.window)
            with torch.no_grad():
                clean = ctx.victim(attacked_stacks(roll, None))
            opt.zero_grad()
            deviation = ((ctx.victim(attacked_stacks(roll, delta)) - clean) ** 2).sum()
            loss = -deviation
            nan_guard(self.name, i, loss)
            loss.backward()
            opt.step()
            with torch.no_grad():
                delta.clamp_(0.0, eps)
            nan_guard(self.name, i, delta)
            self.losses.append(float(loss.detach()))
            self.iterations_done = i + 1
            bar.set_postfix(deviation=f"{-self.losses[-1]:.3f}")
        return delta.detach()
