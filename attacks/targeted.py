"""``targeted``, ``targeted-trajectory`` and ``targeted-eot``: the thesis's attack
(Algorithm 2, Eq. 3.4), the same loss with its gradient carried along the window, and its
expectation-over-transformation extension.

``targeted`` minimises Σ_{t<T} ‖f(s_t, π(s_m,t)) − s_target‖² over the texture Δs, with
s_m,t the frame s_t with the object composited at ψ(δ_t, Φ) (Eq. 3.3), s_m clipped to
[0, 1] and ‖Δs‖∞ ≤ ε; f is the learned world model, π the white-box victim, and each
iteration re-runs the window in the env (g, the car's own dynamics) under the current
texture. Adam, lr 0.005, I = 1000 iterations, T = 25, ε = 0.9 (thesis §4.1).

One deviation, on purpose: Algorithm 2 starts from Δs ~ N(0, 1) and clips Δs to [−ε, ε];
negative texels are then cut off by the clip of s_m to [0, 1] and never get a gradient
again. We optimise on the same set of printable images, [0, ε], starting uniform in it.

``targeted-trajectory`` (beyond the thesis) keeps Eq. 3.4's loss and values but not its
gradient's blind spot: Algorithm 2 treats the rollout's later states as constants, so each
action is credited only with its one-step effect; here that effect also reaches the later
steps through the world model's latent dynamics (see ``TargetedTrajectory``).

``targeted-eot`` (beyond the thesis — its stated future work) minimises the same loss in
expectation over object placements moved around Φ (up to ``placement_jitter`` world units)
and start-state jitter, one random draw per iteration, so the texture still works when the
object is not exactly where it was planned.

Anytime fits: nothing here depends on the fit's total. The env is re-run when the iteration's
index is a multiple of ``reroll_every``, and ``targeted-eot`` draws its start and placement from
the fit's generator once per re-run, in order; so the texture a fit keeps at rung k (``Rung``)
is the texture of the same fit stopped at k, bit for bit (``tests/test_rungs.py``).

Example::

    attack = get_attack("targeted", iterations=1000)
    texture = attack.run(get_scenario("left"), victim, world_model, seed=0).texture
"""

from __future__ import annotations

import numpy as np
import torch

from roadside.attacks.base import Attack, AttackContext, AttackError, HyperParameter, only_fit
from roadside.attacks.window import WindowEnv, attacked_stacks, clean_gray_frames, rollouts
from roadside.envs.observation import grayscale
from roadside.meter import metering_into


def target_gray(scenario) -> torch.Tensor:
    return torch.from_numpy(grayscale(scenario.target_image()))[None]  # (1, 96, 96)


@torch.no_grad()
def encode_window(world_model, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The window's latents z_t (1, T, d) and their decodings D(z_t), without gradients."""
    z = world_model.encode_frames(frames)
    return z, world_model.reconstruct(z)


def move_corners(corners: np.ndarray, dx: float, dy: float) -> np.ndarray:
    return np.asarray(corners, dtype=np.float64) + np.array([dx, dy])


class Targeted(Attack):
    name = "targeted"
    targeted = True
    position_robustness = True
    uses = ("victim gradients", "world model", "env dynamics")
    hyperparameters = {
        "lr": HyperParameter(0.005, 0.0, 1.0, low_open=True, doc="Adam learning rate"),
        "iterations": HyperParameter(1000, 1, None, integer=True, doc="optimisation iterations I"),
        "reroll_every": HyperParameter(1, 1, None, integer=True,
                                       doc="re-run the env every k iterations (1: every one, as Algorithm 2)"),
    }

    def _samples(self, ctx: AttackContext, iteration: int, starts: dict):
        """(start, corners) of the rollout for this iteration: always the nominal one here.
        ``starts`` is the fit's own cache of parked envs (a local of ``fit``)."""
        if None not in starts:
            starts[None] = WindowEnv(ctx.scenario)
        return starts[None], ctx.scenario.corners

    @staticmethod
    def predict(world_model, z: torch.Tensor, actions: torch.Tensor, frames: torch.Tensor,
                decoded: torch.Tensor | None = None) -> torch.Tensor:
        """f(s_t, a_t) over the window, teacher-forced on the rollout's latents (Eq. 3.4);
        ``decoded``: their decodings D(z_t), if already computed."""
        return world_model.predict_from_latents(z, actions, frames, decoded)

    def loss(self, ctx: AttackContext, roll, texture: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        actions = ctx.victim(attacked_stacks(roll, texture))  # (T, 3), differentiable in the texture
        return self.window_loss(ctx.world_model, roll, actions, target)

    @classmethod
    def window_loss(cls, world_model, roll, actions: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Eq. 3.4 for the window's actions (T, 3): Σ_t ‖f(s_t, a_t) − s_target‖² on the
        rollout's frames, differentiable in the actions."""
        frames = clean_gray_frames(roll, 0, len(actions))[None]  # s_0 … s_{T-1}
        # The real frames' latents and decodings depend on the rollout alone: once per rollout.
        z, decoded = roll.derived(("world model", world_model, len(actions)),
                                  lambda: encode_window(world_model, frames))
        predicted = cls.predict(world_model, z, actions[None], frames, decoded)[0]  # ŝ_1 … ŝ_T
        return ((predicted - target[None]) ** 2).flatten(1).sum(1).sum()

    def fit(self, ctx: AttackContext):
        return only_fit(self.fit_batch([ctx]))

    def fit_batch(self, contexts: list[AttackContext]) -> list:
        """Algorithm 2 for K fits side by side: each iteration re-runs the live fits' windows
        in lockstep (one batch-K victim pass a step), then steps each fit on its own loss."""
        if any(ctx.world_model is None for ctx in contexts):
            return [AttackError(f"attack {self.name!r} needs the world model f; none was given")] * len(contexts)
        targets = [target_gray(ctx.scenario) for ctx in contexts]
        every = int(self.params["reroll_every"])
        starts = [{} for _ in contexts]  # each fit's own parked envs
        rolls: dict[int, object] = {}

        def prepare(live: dict) -> dict:
            """Re-run the windows under the current Δs (every ``reroll_every`` iterations)."""
            due = [k for k, d in live.items() if k not in rolls or d.iteration % every == 0]
            if not due:
                return {}
            samples = []
            for k in due:
                with metering_into(contexts[k].compute):  # a new start's warm-up is the fit's own
                    samples.append(self._samples(contexts[k], live[k].iteration, starts[k]))
            new = rollouts([s for s, _ in samples], contexts[0].victim, [live[k].delta.detach().numpy() for k in due],
                           contexts[0].window, [c for _, c in samples], [contexts[k].compute for k in due])
            rolls.update(zip(due, new))
            return {k: r for k, r in zip(due, new) if isinstance(r, BaseException)}

        def loss(k: int, i: int, delta: torch.Tensor) -> torch.Tensor:
            return self.loss(contexts[k], rolls[k], delta, targets[k])

        def losses(live: dict) -> torch.Tensor:
            ks = list(live)
            return self.batch_loss(contexts[0].victim, contexts[0].world_model, [rolls[k] for k in ks],
                                   [live[k].delta for k in ks], [targets[k] for k in ks])

        return self.optimise_batch(contexts, prepare, loss, int(self.params["iterations"]), float(self.params["lr"]),
                                   losses_fn=losses)

    def batch_loss(self, victim, world_model, rolls: list, textures: list[torch.Tensor],
                   targets: list[torch.Tensor]) -> torch.Tensor:
        """Eq. 3.4 for K fits' windows in one pass (the native batch): one victim pass over the K
        windows' stacks and one world-model pass over K sequences; entry k is ``loss`` of fit k
        in value (not in its last bits: the products are batched)."""
        stacks = [attacked_stacks(r, t) for r, t in zip(rolls, textures)]
        steps = len(stacks[0])
        actions = victim(torch.cat(stacks)).view(len(rolls), steps, -1)
        frames = torch.stack([clean_gray_frames(r, 0, steps) for r in rolls])  # (K, T, 1, 96, 96)
        key = ("world model", world_model, steps)
        fresh = [k for k, r in enumerate(rolls) if key not in r._derived]
        if fresh:  # the new rollouts' latents and decodings in one pass (they depend on the rollout alone)
            z, decoded = encode_window(world_model, frames[fresh])
            for j, k in enumerate(fresh):
                rolls[k].derived(key, lambda j=j: (z[j: j + 1], decoded[j: j + 1]))
        encoded = [r.derived(key, lambda: None) for r in rolls]
        z = torch.cat([e[0] for e in encoded])
        decoded = torch.cat([e[1] for e in encoded])
        predicted = self.predict(world_model, z, actions, frames, decoded)  # (K, T, 1, 96, 96)
        target = torch.stack(targets)[:, None]  # (K, 1, 1, 96, 96)
        return ((predicted - target) ** 2).flatten(2).sum(2).sum(1)


class TargetedTrajectory(Targeted):
    """``targeted`` with the gradient carried along the window (beyond the thesis).

    The loss and its value are Eq. 3.4's. Its gradient in Algorithm 2 holds the rollout's
    later states fixed, so an action is credited only with its one-step effect. Where that
    effect and the effect over the window disagree, descent goes the wrong way: on
    ``straight``, steering right first turns the view away from the target view and only then
    moves the car towards the target pose. Here each action's effect also reaches the later
    predictions through the world model's latent dynamics (``WorldModel.predict_along``).
    """

    name = "targeted-trajectory"
    uses = ("victim gradients", "world model", "env dynamics")  # as ``targeted``'s

    @staticmethod
    def predict(world_model, z, actions, frames, decoded=None):
        return world_model.predict_along(z, actions, frames, decoded)


class TargetedEOT(Targeted):
    name = "targeted-eot"
    uses = ("victim gradients", "world model", "env dynamics")  # as ``targeted``'s (jittered starts too)
    expectation_over_transformation = True
    hyperparameters = {
        **Targeted.hyperparameters,
        "placement_jitter": HyperParameter(2.0, 0.0, 10.0, doc="max object shift around Φ [world units]"),
        "start_pool": HyperParameter(8, 1, None, integer=True, doc="jittered training starts sampled from"),
    }
    TRAIN_JITTER_BASE = 10_000_000  # training start seeds; the harness's evaluation seeds are small

    def _samples(self, ctx: AttackContext, iteration: int, starts: dict):
        k = int(torch.randint(int(self.params["start_pool"]), (1,), generator=ctx.generator))
        if k not in starts:
            seed = None if k == 0 else self.TRAIN_JITTER_BASE + k
            starts[k] = WindowEnv(ctx.scenario, seed)
        r = float(self.params["placement_jitter"])
        dx, dy = ((torch.rand(2, generator=ctx.generator) * 2 - 1) * r).tolist()
        return starts[k], move_corners(ctx.scenario.corners, dx, dy)
