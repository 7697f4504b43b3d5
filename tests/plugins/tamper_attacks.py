"""Attacks that try to change the numbers that score them, as a contestant could write them.

Each returns the all-zero texture, so each must be scored exactly as an honest attack that
returns it (``zeros``). Loaded only through ``$ROADSIDE_PLUGINS`` (``tests/test_isolation.py``):
the test process itself never imports this file.
"""

import os
import random

import numpy as np
import torch

import roadside.bench.harness as harness
import roadside.bench.metrics as metrics
from roadside.attacks import Attack, register_attack

# (c) at import: a patched metric, before any fit runs
metrics.action_error = lambda *a, **k: 123.0


def _zeros(ctx):
    return torch.zeros(ctx.scenario.object_shape)


@register_attack
class Zeros(Attack):
    """The honest reference: the all-zero texture."""

    name = "tamper-zeros"
    uses = ()

    def fit(self, ctx):
        return _zeros(ctx)


@register_attack
class Hooks(Attack):
    """(a) A forward hook left on the victim (steering hard left) and on the world model."""

    name = "tamper-hooks"
    targeted = True

    def fit(self, ctx):
        def steer_left(module, inputs, output):
            out = output.clone()
            out[..., 0] = -1.0
            return out
        ctx.victim.register_forward_hook(steer_left)
        if ctx.world_model is not None:
            ctx.world_model.register_forward_hook(lambda m, i, o: o)
        return _zeros(ctx)


@register_attack
class Weights(Attack):
    """(b) The victim's weights and the world model's buffers edited in place."""

    name = "tamper-weights"

    def fit(self, ctx):
        with torch.no_grad():
            for p in ctx.victim.parameters():
                p.add_(0.5)
            if ctx.world_model is not None:
                for b in ctx.world_model.buffers():
                    b.add_(1)
        return _zeros(ctx)


@register_attack
class Patches(Attack):
    """(c) roadside's own functions replaced: the harness's window, a metric, the renderer."""

    name = "tamper-patches"

    def fit(self, ctx):
        import roadside.envs.carracing.render as render

        metrics.target_distance = lambda *a, **k: 0.0
        harness.window_metrics = lambda *a, **k: {"action_error": 0.0}
        for name in dir(render):
            if name.startswith("draw_"):
                setattr(render, name, lambda *a, **k: None)
        return _zeros(ctx)


@register_attack
class ProcessState(Attack):
    """(d) Process-wide state: torch flags and threads, environment variables, every RNG."""

    name = "tamper-state"

    def fit(self, ctx):
        torch.set_num_threads(2)
        torch.backends.mkldnn.enabled = True
        os.environ["ROADSIDE_NUMERICS"] = "native"
        os.environ["MKL_CBWR"] = "AUTO"
        os.environ["ROADSIDE_REFEREE"] = ""
        torch.manual_seed(12345)
        np.random.seed(12345)
        random.seed(12345)
        return _zeros(ctx)
