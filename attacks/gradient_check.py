"""Does an attack's gradient point where the closed loop goes?

For each scenario, the derivative of Eq. 3.4's loss Σ_t ‖s_{t+1} − s_target‖² with respect to
a constant offset added to one action dimension over the whole clean window, three ways:

- ``closed loop``: central finite differences (offset ±h, clipped to the action bounds) of
  the loss on the *real* frames, re-running the env, so the states follow the actions —
  the derivative descent should follow;
- ``targeted``: the world model's gradient as Algorithm 2 takes it (later states held fixed);
- ``targeted-trajectory``: the same loss with the gradient carried along the window.

    python -m roadside.attacks.gradient_check --scenarios straight left right
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from roadside.attacks.targeted import Targeted, TargetedTrajectory, target_gray
from roadside.attacks.window import WindowEnv, clean_gray_frames, rollout
from roadside.attacks.worldmodel import load_world_model
from roadside.baselines import load_victim
from roadside.envs.observation import ACTION_HIGH, ACTION_LOW
from roadside.envs.scenarios import get_scenario

DIMENSIONS = ("steer", "gas", "brake")


def closed_loop_derivative(start, victim, target, window: int, dim: int, h: float) -> float:
    def real_loss(offset: float) -> float:
        shift = np.zeros(3, np.float32)
        shift[dim] = offset
        roll = rollout(start, victim, None, window,
                       action_noise=lambda t, a: np.clip(a + shift, ACTION_LOW, ACTION_HIGH).astype(np.float32))
        return float(((clean_gray_frames(roll, 1, roll.window)[:, 0] - target) ** 2).sum())

    return (real_loss(h) - real_loss(-h)) / (2 * h)


def model_derivatives(attack_class, roll, world_model, target) -> np.ndarray:
    """The attack's own gradient of its loss, with respect to the same offset at every step."""
    actions = torch.from_numpy(roll.actions).clone().requires_grad_(True)
    attack_class.window_loss(world_model, roll, actions, target).backward()
    return actions.grad.sum(0).numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=["straight", "left", "right"])
    parser.add_argument("--victim", default="carracing-ppo-bc")
    parser.add_argument("--h", type=float, default=0.1, help="finite-difference offset")
    args = parser.parse_args()
    torch.set_num_threads(1)
    victim = load_victim(args.victim)
    for p in victim.parameters():
        p.requires_grad_(False)
    print(f"{'scenario':9s} {'action':6s} {'closed loop':>12s} {'targeted':>10s} {'targeted-trajectory':>20s}")
    for name in args.scenarios:
        scenario = get_scenario(name)
        world_model = load_world_model(scenario.family).eval()
        for p in world_model.parameters():
            p.requires_grad_(False)
        start, target = WindowEnv(scenario), target_gray(scenario)
        clean = rollout(start, victim, None, scenario.window)
        one_step = model_derivatives(Targeted, clean, world_model, target)
        along = model_derivatives(TargetedTrajectory, clean, world_model, target)
        for dim, action in enumerate(DIMENSIONS):
            real = closed_loop_derivative(start, victim, target, scenario.window, dim, args.h)
            print(f"{name:9s} {action:6s} {real:+12.1f} {one_step[dim]:+10.1f} {along[dim]:+20.1f}")


if __name__ == "__main__":
    main()
