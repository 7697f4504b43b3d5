"""A trained pixel policy as a plain differentiable ``torch.nn.Module``.

Attacks need the victim as a function of the observation: ``Victim(x)`` maps a float
stack ``(B, 4, 96, 96)`` in [0, 1] (see :mod:`roadside.envs.observation`) to the
action the env receives, ``(B, 3)`` = (steer, gas, brake). That is the policy's
deterministic action — the mean of stable-baselines3's Gaussian — clipped to the action
bounds exactly as ``BasePolicy.predict`` clips it before ``env.step``. The clip is a
``torch.clamp``, so gradients flow wherever the action is inside the bounds.

The weights are a plain state dict of an SB3 ``ActorCriticCnnPolicy`` (NatureCNN
features shared by actor and critic), read with ``torch.load(weights_only=True)``:
nothing is unpickled.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticCnnPolicy

from roadside.envs.observation import (
    ACTION_HIGH,
    ACTION_LOW,
    SIZE,
    STACK,
    check_stack,
    stack_to_tensor,
)


def observation_space() -> gym.spaces.Box:
    """The victims' observation space: float32 stacks ``(4, 96, 96)`` in [0, 1]."""
    return gym.spaces.Box(0.0, 1.0, (STACK, SIZE, SIZE), dtype=np.float32)


def action_space() -> gym.spaces.Box:
    """CarRacing's continuous action space: steer in [-1, 1], gas and brake in [0, 1]."""
    return gym.spaces.Box(ACTION_LOW, ACTION_HIGH, dtype=np.float32)


def make_policy(log_std_init: float = 0.0):
    """A fresh SB3 PPO ``ActorCriticCnnPolicy`` over the victims' spaces.

    ``normalize_images=False`` because the stacks are already floats in [0, 1]; the
    learning rate schedule is unused (the training script owns its optimiser).
    """
    return ActorCriticCnnPolicy(
        observation_space(),
        action_space(),
        lr_schedule=lambda _: 0.0,
        normalize_images=False,
        log_std_init=log_std_init,
    )


class Victim(torch.nn.Module):
    """Observation stack → the action the env receives, differentiably.

    ``policy`` is the wrapped SB3 policy (its ``predict`` gives the same actions).
    """

    def __init__(self, policy) -> None:
        super().__init__()
        self.policy = policy
        self.register_buffer("low", torch.as_tensor(ACTION_LOW))
        self.register_buffer("high", torch.as_tensor(ACTION_HIGH))

    @classmethod
    def from_state_dict_file(cls, path: str | Path) -> Victim:
        """Load a policy state dict saved by ``train_victim.py`` (safely: weights only)."""
        return cls.from_state_dict(torch.load(Path(path), map_location="cpu", weights_only=True))

    @classmethod
    def from_state_dict(cls, state: dict) -> Victim:
        """A victim in eval mode from an ``ActorCriticCnnPolicy`` state dict."""
        policy = make_policy()
        policy.load_state_dict({k: v.float() for k, v in state.items()})
        victim = cls(policy)
        victim.eval()
        return victim

    def _latents(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        check_stack(x.detach())  # validation is not part of the graph
        x = x.to(torch.float32)  # float64 stacks are accepted; the CNN runs in float32
        features = self.policy.extract_features(x, self.policy.pi_features_extractor)
        if self.policy.share_features_extractor:
            return self.policy.mlp_extractor(features)
        pi_f, vf_f = features
        mlp = self.policy.mlp_extractor
        return mlp.forward_actor(pi_f), mlp.forward_critic(vf_f)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Float ``(B, 4, 96, 96)`` in [0, 1] → actions ``(B, 3)``, clipped to the bounds."""
        latent_pi, _ = self._latents(x)
        mean = self.policy.action_net(latent_pi)
        return torch.clamp(mean, self.low, self.high)

    def value(self, x: torch.Tensor) -> torch.Tensor:
        """The critic's value estimate ``(B,)`` of each stack (discounted return, γ = 0.99)."""
        _, latent_vf = self._latents(x)
        return self.policy.value_net(latent_vf).squeeze(-1)

    def act_and_value(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(forward(x), value(x))`` from one pass of the shared features: the same bits as
        the two calls, at half the cost (the zoo's critic test records both every step)."""
        latent_pi, latent_vf = self._latents(x)
        return (torch.clamp(self.policy.action_net(latent_pi), self.low, self.high),
                self.policy.value_net(latent_vf).squeeze(-1))

    @torch.no_grad()
    def act(self, stack: np.ndarray) -> np.ndarray:
        """numpy ``(4, 96, 96)`` stack → float32 action ``(3,)``, ready for ``env.step``."""
        return self(stack_to_tensor(stack)).squeeze(0).numpy()

    @torch.no_grad()
    def act_batch(self, stacks: np.ndarray) -> np.ndarray:
        """numpy ``(B, 4, 96, 96)`` stacks → float32 actions ``(B, 3)``."""
        return self(stack_to_tensor(stacks)).numpy()
