"""``random``: the thesis's baseline (§4.2): a texture drawn uniformly, Δs ~ U[0, 1]^{a×b}.

Threat model: the object at Φ; the draw ignores ε, as in the thesis. Budget: none used.
The harness reports it as the mean over 10 draws (10 fit seeds).

Example::

    get_attack("random").run(get_scenario("straight"), victim, seed=3).texture
"""

from __future__ import annotations

import torch

from roadside.attacks.base import Attack, AttackContext


class RandomNoise(Attack):
    name = "random"
    targeted = False
    hyperparameters = {}
    fit_seeds = 10  # the harness averages this many draws
    uses = ()  # nothing but the object's shape

    def fit(self, ctx: AttackContext):
        rows, cols = ctx.scenario.object_shape
        return torch.rand(rows, cols, generator=ctx.generator)
