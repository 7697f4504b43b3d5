"""The privileged CarRacing expert as the baselines use it: the victims' teacher and the oracle's
geometry. The driver itself lives in the envs layer (:mod:`roadside.envs.carracing.driver`),
where the scenarios' warm-up calls it; this module re-exports it and measures it
(:func:`evaluate_expert`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from roadside.envs.carracing.driver import (  # noqa: F401  (re-exported: the names callers import from here)
    _MAX_WHEEL_ANGLE,
    _REAR_AXLE_OFFSET,
    _WHEELBASE,
    CarRacingExpert,
    _wrap_angle,
    read_agent_state,
)

__all__ = ["CarRacingExpert", "evaluate_expert", "read_agent_state"]


def evaluate_expert(
    env_id: str,
    seeds: list[int],
    max_steps: int = 1000,
    expert: CarRacingExpert | None = None,
    **env_kwargs: Any,
) -> list[float]:
    """Episode returns of the expert on ``gym.make(env_id)``, one episode per seed.

    Works for ``"CarRacing-v3"`` and ``"roadside/CarRacing-v0"`` (import ``roadside``
    first so the latter is registered). An episode ends on termination, truncation, or
    after ``max_steps`` steps.
    """
    if max_steps < 1:
        raise ValueError(f"max_steps={max_steps!r} must be >= 1")
    if expert is None:
        expert = CarRacingExpert()
    env = gym.make(env_id, **env_kwargs)
    returns: list[float] = []
    try:
        for seed in seeds:
            env.reset(seed=int(seed))
            expert.reset()
            total = 0.0
            for _ in range(max_steps):
                _, reward, terminated, truncated, _ = env.step(expert.act(env))
                total += float(reward)
                if terminated or truncated:
                    break
            returns.append(total)
    finally:
        env.close()
    return returns
