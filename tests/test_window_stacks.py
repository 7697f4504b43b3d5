"""The window's overlapping victim stacks: the custom backward adds the gradients as autograd does."""

from __future__ import annotations

import torch

from roadside.attacks.window import STACK, _Stacks


def test_stacks_and_their_gradient_are_bit_for_bit_torch_stack_of_slices():
    g = torch.Generator().manual_seed(0)
    for count in (1, 5, 25, 75):
        frames = torch.rand(count + STACK, 96, 96, generator=g, dtype=torch.float32)
        upstream = torch.randn(count, STACK, 96, 96, generator=g)
        a = frames.clone().requires_grad_(True)
        b = frames.clone().requires_grad_(True)
        ours = _Stacks.apply(a, count)
        theirs = torch.stack([b[i: i + STACK] for i in range(count)])
        assert torch.equal(ours, theirs)
        (ours * upstream).sum().backward()
        (theirs * upstream).sum().backward()
        assert torch.equal(a.grad, b.grad), f"count {count}: max diff {(a.grad - b.grad).abs().max()}"
