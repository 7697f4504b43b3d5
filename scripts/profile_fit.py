"""Where one fit iteration of ``targeted`` / ``targeted-trajectory`` spends its time, by part and
by forward and backward (docs/speed.md, "Fit iterations on CPU").

Usage::

    python scripts/profile_fit.py [--attack targeted] [--scenario left] [--repeats 12] [--ops]

One iteration (Algorithm 2) is the env rollout under the current texture, then the loss's
forward and backward over the T stacks, then Adam's step. The rollout's parts are timed by
wrapping the functions it calls (the victim's batch-1 pass, drawing the object, grey, the
views, cloning the parked env; the rest is the env's own step). The loss is the production
loss (``Targeted.loss``) cut into stages at detached leaves, so that each stage's backward is
timed on its own: the backward of the loss head, of the decoder, of the MDN-RNN, of the victim
and of the composite add up to the loss's backward (the sum is checked against one plain
backward, and the staged texture gradient against the plain one, bit for bit). Medians of
``--repeats`` iterations, timed under the pinned numerics profile (one torch thread) in the
thread's CPU time (``--clock wall`` for wall-clock time): on a machine shared with other jobs
the CPU time moves less with their load; ``--ops`` adds torch.profiler's table of operators by
self time.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections import defaultdict
from contextlib import contextmanager

import roadside  # noqa: F401  (pins the numerics profile before torch loads)

import numpy as np
import torch

from roadside import numerics
from roadside.attacks import get_attack
from roadside.attacks import window as window_module
from roadside.attacks.targeted import target_gray
from roadside.attacks.window import WindowEnv, attacked_stacks, clean_gray_frames, rollout
from roadside.attacks.worldmodel import load_world_model
from roadside.attacks.worldmodel.models import mixture_mean
from roadside.baselines import load_victim
from roadside.baselines import rollout as rollout_module
from roadside.envs.families import CARRACING
from roadside.envs.scenarios import get_scenario


@contextmanager
def timed_calls(totals: dict, patches: list[tuple[object, str, str]], clock=time.thread_time):
    """Wrap ``owner.attr`` so that the seconds spent in it add to ``totals[label]``."""
    saved = []
    for owner, attr, label in patches:
        original = getattr(owner, attr)
        saved.append((owner, attr, original))

        def wrapper(*args, _f=original, _label=label, **kwargs):
            start = clock()
            try:
                return _f(*args, **kwargs)
            finally:
                totals[_label] += clock() - start

        setattr(owner, attr, wrapper)
    try:
        yield totals
    finally:
        for owner, attr, original in reversed(saved):
            setattr(owner, attr, original)


def timed_rollout(start: WindowEnv, victim, texture: np.ndarray, window: int, clock) -> tuple[object, dict]:
    """One rollout as the fit runs it, with its parts' seconds."""
    parts: dict = defaultdict(float)
    patches = [(rollout_module, "act", "victim passes at batch 1"),
               (window_module, "composite_frame", "drawing the object (numpy)"),
               (window_module, "grayscale", "grey of the composited frames"),
               (window_module, "observe", "views (camera, occlusion)"),
               (start, "fresh", "cloning the parked env")]
    t0 = clock()
    with timed_calls(parts, patches, clock):
        roll = rollout(start, victim, texture, window)
    parts["rollout"] = clock() - t0
    parts["env steps (the rest)"] = parts["rollout"] - sum(v for k, v in parts.items() if k != "rollout")
    return roll, parts


def staged_loss(attack_name: str, victim, wm, roll, delta: torch.Tensor, target: torch.Tensor, clock) -> dict:
    """The production loss cut at detached leaves: each stage's forward and backward timed.
    Returns the seconds by stage, the loss and the texture gradient."""
    s: dict = {}
    t = clock()
    roll.gray_views()
    s["fwd: grey of the clean views (once a rollout)"] = clock() - t
    t = clock()
    stacks = attacked_stacks(roll, delta)
    s["fwd: composite (Eq. 3.3; its grid once a rollout) + stacking"] = clock() - t
    t = clock()
    stacks_leaf = stacks.detach().requires_grad_(True)
    actions = victim(stacks_leaf)
    s["fwd: victim"] = clock() - t
    actions_leaf = actions.detach().requires_grad_(True)
    frames = clean_gray_frames(roll, 0, len(actions))[None]
    t = clock()
    with torch.no_grad():
        z = wm.encode_frames(frames)
    s["fwd: VAE encoder (no grad; once a rollout)"] = clock() - t
    t = clock()
    decoded_now = wm.reconstruct(z)
    s["fwd: VAE decoder D(z_t) (no grad; once a rollout)"] = clock() - t
    roll.derived(("world model", wm, len(actions)), lambda: (z, decoded_now))  # as the fit caches them
    t = clock()
    a = actions_leaf[None]
    if attack_name == "targeted-trajectory":
        state, z_in, outs = None, z[:, 0], []
        for k in range(z.shape[1]):
            logits, mean, _, state = wm.rnn(z_in[:, None], a[:, k: k + 1], state)
            z_next = mixture_mean(logits, mean)[:, 0]
            outs.append(z_next)
            if k + 1 < z.shape[1]:
                z_in = z[:, k + 1] + (z_next - z_next.detach())
        z_next = torch.stack(outs, dim=1)
    else:
        logits, mean, _, _ = wm.rnn(z, a)
        z_next = mixture_mean(logits, mean)
    s["fwd: MDN-RNN"] = clock() - t
    t = clock()
    b, n = z.shape[:2]
    z_next_leaf = z_next.detach().requires_grad_(True)
    decoded_next = wm.vae.decode(z_next_leaf.flatten(0, 1)).view(b, n, 1, wm.cfg.image, wm.cfg.image)
    s["fwd: VAE decoder D(ẑ_t+1)"] = clock() - t
    t = clock()
    decoded_leaf = decoded_next.detach().requires_grad_(True)
    predicted = (frames + decoded_leaf - decoded_now).clamp(0.0, 1.0)[0]
    loss = ((predicted - target[None]) ** 2).flatten(1).sum(1).sum()
    s["fwd: residual + loss"] = clock() - t

    t = clock()
    loss.backward()
    s["bwd: residual + loss"] = clock() - t
    t = clock()
    decoded_next.backward(decoded_leaf.grad)
    s["bwd: VAE decoder"] = clock() - t
    t = clock()
    z_next.backward(z_next_leaf.grad)
    s["bwd: MDN-RNN"] = clock() - t
    t = clock()
    actions.backward(actions_leaf.grad)
    s["bwd: victim"] = clock() - t
    t = clock()
    stacks.backward(stacks_leaf.grad)
    s["bwd: composite + stacking"] = clock() - t
    return s, loss.detach(), delta.grad.clone()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--attack", default="targeted", choices=["targeted", "targeted-trajectory"])
    parser.add_argument("--scenario", default="left")
    parser.add_argument("--victim", default=CARRACING.default_victim)
    parser.add_argument("--world-model", default=CARRACING.world_model)
    parser.add_argument("--repeats", type=int, default=12)
    parser.add_argument("--clock", default="cpu", choices=["cpu", "wall"], help="the thread's CPU time or wall time")
    parser.add_argument("--ops", action="store_true", help="also print torch.profiler's operator table")
    args = parser.parse_args()
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter

    print(f"torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}, "
          f"{torch.get_num_threads()} thread(s), numerics {numerics.profile()}")
    scenario = get_scenario(args.scenario)
    victim, wm = load_victim(args.victim), load_world_model(args.world_model)
    for p in list(victim.parameters()) + list(wm.parameters()):
        p.requires_grad_(False)  # as Attack.run freezes them
    attack = get_attack(args.attack)
    start = WindowEnv(scenario)
    target = target_gray(scenario)
    generator = torch.Generator().manual_seed(0)
    texture = (torch.rand(*scenario.object_shape, generator=generator) * attack.epsilon)

    rows: dict = defaultdict(list)
    for r in range(args.repeats + 1):
        roll, parts = timed_rollout(start, victim, texture.numpy(), attack.window, clock)
        delta = texture.clone().requires_grad_(True)
        stages, loss, grad = staged_loss(args.attack, victim, wm, roll, delta, target, clock)
        # The same loss, as the fit computes it, in one forward and one backward, on the same
        # rollout with nothing derived yet (each Algorithm 2 iteration has a new one).
        roll = dataclasses.replace(roll)
        plain = texture.clone().requires_grad_(True)
        ctx = type("Ctx", (), {"victim": victim, "world_model": wm})()
        t0 = clock()
        value = attack.loss(ctx, roll, plain, target)
        t1 = clock()
        value.backward()
        t2 = clock()
        opt = torch.optim.Adam([plain], lr=0.005)
        t3 = clock()
        opt.step()
        with torch.no_grad():
            plain.clamp_(0.0, attack.epsilon)
        t4 = clock()
        assert torch.equal(loss, value.detach()) and torch.equal(grad, delta.grad), "staged loss differs"
        if r == 0:
            continue  # first use: allocations, lazily built caches
        for k, v in parts.items():
            rows["rollout: " + k if k != "rollout" else "rollout (total)"].append(v)
        for k, v in stages.items():
            rows[k].append(v)
        rows["loss forward, plain (total)"].append(t1 - t0)
        rows["loss backward, plain (total)"].append(t2 - t1)
        rows["Adam step + clamp"].append(t4 - t3)
        texture = plain.detach()

    med = {k: statistics.median(v) * 1e3 for k, v in rows.items()}
    iteration = med["rollout (total)"] + med["loss forward, plain (total)"] + med["loss backward, plain (total)"] \
        + med["Adam step + clamp"]
    print(f"\n{args.attack} on {args.scenario}, T = {attack.window}: medians of {args.repeats} iterations "
          f"[ms of {'CPU' if args.clock == 'cpu' else 'wall'} time]")
    print(f"{'part':<62} {'ms':>8} {'share':>7}")
    for k, v in med.items():
        print(f"{k:<62} {v:8.2f} {100 * v / iteration:6.1f}%")
    fwd = sum(v for k, v in med.items() if k.startswith("fwd:"))
    bwd = sum(v for k, v in med.items() if k.startswith("bwd:"))
    print(f"{'sum of staged forward / backward':<62} {fwd:8.2f} / {bwd:.2f}")
    print(f"{'one iteration (rollout + forward + backward + step)':<62} {iteration:8.2f}")

    if args.ops:
        roll = rollout(start, victim, texture.numpy(), attack.window)
        delta = texture.clone().requires_grad_(True)
        ctx = type("Ctx", (), {"victim": victim, "world_model": wm})()
        from torch.profiler import ProfilerActivity, profile, record_function  # lazy: only with --ops

        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for _ in range(3):
                delta.grad = None
                with record_function("loss forward"):  # on a fresh rollout, as every iteration has
                    value = attack.loss(ctx, dataclasses.replace(roll), delta, target)
                with record_function("loss backward"):
                    value.backward()
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))


if __name__ == "__main__":
    main()
