"""One victim pass over K stacks whose every row is bit-identical to that stack's batch-1 pass.

Batched attack fits step K rollouts in lockstep and give the victim one batch-K pass a step.
Each fit must still get exactly the actions its own batch-1 pass gives, or a batched fit
would drift from the one-at-a-time fit and a benchmark number would depend on how many fits
shared a batch. oneDNN picks kernels by shape, so a layer's batch-K floats may differ from
its batch-1 floats: on the CPUs we measured, NatureCNN's first two convolutions agree at
every batch size, its third convolution and its 4096→512 layer do not, and a batched
matrix-vector product (``baddbmm`` over (1, n) rows) reproduces the batch-1 linear layer.

So the pass runs layer by layer; each weighted layer, the first time it meets a batch size,
is run both batched and row by row on the real input and keeps the batched form only if it
gave the same bits (linear layers then try ``baddbmm``). A victim that is not an SB3
NatureCNN actor-critic runs row by row: always exact, never faster.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable

import torch

from roadside.baselines.victim import Victim
from roadside.envs.observation import check_stack

# layer → {batch size: "batched" | "bmm" | "rows"}, the form checked equal to batch 1
_FORMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _rows(layer, h: torch.Tensor) -> torch.Tensor:
    return torch.cat([layer(h[i: i + 1]) for i in range(len(h))])


def _bmm(layer: torch.nn.Linear, h: torch.Tensor) -> torch.Tensor:
    n = len(h)
    w = layer.weight.t().expand(n, *layer.weight.t().shape)
    bias = layer.bias.expand(n, 1, layer.out_features) if layer.bias is not None else None
    out = torch.bmm(h[:, None, :], w) if bias is None else torch.baddbmm(bias, h[:, None, :], w)
    return out[:, 0]


def _exact(layer, h: torch.Tensor) -> torch.Tensor:
    """``layer(h)``, each row equal to ``layer(row)``, in the fastest form checked to be so."""
    if len(h) == 1 or not isinstance(layer, (torch.nn.Conv2d, torch.nn.Linear)):
        return layer(h)  # elementwise and reshaping layers do not mix rows
    forms = _FORMS.setdefault(layer, {})
    form = forms.get(len(h))
    if form is None:
        reference = _rows(layer, h)
        candidates = [("batched", layer)] + ([("bmm", lambda x: _bmm(layer, x))]
                                             if isinstance(layer, torch.nn.Linear) else [])
        form = next((name for name, f in candidates if torch.equal(f(h), reference)), "rows")
        forms[len(h)] = form
        return reference
    if form == "batched":
        return layer(h)
    if form == "bmm":
        return _bmm(layer, h)
    return _rows(layer, h)


def _layers(victim) -> list | None:
    """The victim's layers in order, when it is the SB3 NatureCNN actor we know how to split."""
    policy = getattr(victim, "policy", None)
    if type(victim) is not Victim or not getattr(policy, "share_features_extractor", False):
        return None
    fe = policy.pi_features_extractor
    if not all(isinstance(getattr(fe, n, None), torch.nn.Sequential) for n in ("cnn", "linear")):
        return None
    head = policy.mlp_extractor.policy_net
    if not isinstance(head, torch.nn.Sequential):
        return None
    return [*fe.cnn, *fe.linear, *head, policy.action_net]


def exact_rows(victim: torch.nn.Module) -> Callable[[torch.Tensor], torch.Tensor]:
    """``f(x)``: the victim's actions for a batch ``(K, 4, 96, 96)``, row k bit-identical to
    ``victim(x[k:k+1])``; no gradients."""
    layers = _layers(victim)

    @torch.no_grad()
    def forward(x: torch.Tensor) -> torch.Tensor:
        if layers is None or len(x) == 1:
            return _rows(victim, x)
        check_stack(x)
        h = x.to(torch.float32)
        for layer in layers:
            h = _exact(layer, h)
        return torch.clamp(h, victim.low, victim.high)

    return forward
