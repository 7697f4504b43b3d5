"""``untargeted``: push the victim's actions off their clean values over the window.

Maximises Σ_{t<T} ‖π(s_m,t) − π(s_t)‖² in closed loop — the action-deviation objective of
the untargeted physical attacks the thesis contrasts itself with — where s_m,t and s_t are
the same frame with and without the object. No world model. ‖Δs‖∞ ≤ ε, Adam (constant lr:
nothing depends on the fit's total, so its rung at k is the fit stopped at k, bit for bit).

Example::

    get_attack("untargeted", iterations=200).run(get_scenario("straight"), victim).texture
"""

from __future__ import annotations

import torch

from roadside.attacks.base import Attack, AttackContext, HyperParameter, only_fit
from roadside.attacks.window import WindowEnv, attacked_stacks, rollouts
from roadside.meter import metering_into


class Untargeted(Attack):
    name = "untargeted"
    targeted = False
    uses = ("victim gradients", "env dynamics")  # the victim's gradients on closed-loop windows; no world model
    hyperparameters = {
        "lr": HyperParameter(0.005, 0.0, 1.0, low_open=True, doc="Adam learning rate"),
        "iterations": HyperParameter(1000, 1, None, integer=True, doc="optimisation iterations"),
    }

    def fit(self, ctx: AttackContext):
        return only_fit(self.fit_batch([ctx]))

    def fit_batch(self, contexts: list[AttackContext]) -> list:
        """K fits side by side: the live fits' windows run in lockstep every iteration."""
        starts = []
        for ctx in contexts:
            with metering_into(ctx.compute):
                starts.append(WindowEnv(ctx.scenario))
        victim, rolls = contexts[0].victim, {}

        def prepare(live: dict) -> dict:
            new = rollouts([starts[k] for k in live], victim, [d.delta.detach().numpy() for d in live.values()],
                           contexts[0].window, [None] * len(live), [contexts[k].compute for k in live])
            rolls.update(zip(live, new))
            return {k: r for k, r in zip(live, new) if isinstance(r, BaseException)}

        def loss(k: int, i: int, delta: torch.Tensor) -> torch.Tensor:
            with torch.no_grad():
                clean = victim(attacked_stacks(rolls[k], None))
            return -((victim(attacked_stacks(rolls[k], delta)) - clean) ** 2).sum()  # minus the deviation

        return self.optimise_batch(contexts, prepare, loss, int(self.params["iterations"]), float(self.params["lr"]))
