"""Adversarial training against the physical object: what the defended victims train on.

The threat model is one printed object of the scenario's size lying beside the road. A
defended victim is trained by the BC + DAgger loop of :mod:`roadside.baselines.dagger` on
episodes whose roadside holds such objects: every episode, ``n_objects`` are placed off
the road at random places along it (a random side, a random gap from the kerb), each with
a texture drawn from a :class:`TexturePool`: uniform noise, flat colours, blocks, and
textures *fitted by the attacks* — those shipped in the leaderboard's entries against the
undefended victim, and, after every DAgger round, new ones fitted against the current
student (:meth:`TexturePool.refit`), as adversarial training does. The expert reads the
simulator state, never the pixels, so its labels teach the student to drive as if the
objects were not there.

Everything is drawn from the training loop's seeded generator, so a run is reproducible.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from roadside.attacks import get_attack
from roadside.attacks.base import Budget, FitJob
from roadside.baselines.victim import Victim
from roadside.bench.mining import near, overlaps, quad
from roadside.envs.family import get_family
from roadside.envs.scenarios import get_scenario, list_scenarios
from roadside.envs.suites import list_suites
from roadside.files import sha256_of
from roadside.paths import entries_dir

log = logging.getLogger("roadside.bench.defence")


# --------------------------------------------------------------------------- the road
def road_frames(env, family: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The road's centre points ``(N, 2)``, unit directions ``(N, 2)`` and half widths ``(N,)``
    (the family's ``road_frames``; ``ValueError`` for a family without them)."""
    centre, ahead, half = get_family(family).road_frames_of(env)
    norm = np.linalg.norm(ahead, axis=1, keepdims=True)
    keep = norm[:, 0] > 1e-9
    return centre[keep], ahead[keep] / norm[keep], half[keep]


def _threat_object(family: str):
    """The family's first hand-placed scenario (else the first instance of its first mined
    suite that exists): its object is the threat model's."""
    names = list_scenarios(family=family)
    for suite in [] if names else [s for s in get_family(family).mined_suites() if s in list_suites()][:1]:
        names = list_scenarios(family=family, suite=suite)
    if not names:
        raise ValueError(f"family {family!r} has no scenario to take the threat model's object from")
    return get_scenario(names[0])


def object_size(family: str) -> tuple[float, float]:
    """(across, along) of the family's hand-placed scenarios' object, in world units."""
    c = _threat_object(family).corners
    return float(np.linalg.norm(c[1] - c[0])), float(np.linalg.norm(c[3] - c[0]))


def object_shape(family: str) -> tuple[int, int]:
    """(rows, cols) of the texture of the family's hand-placed scenarios' object."""
    return tuple(_threat_object(family).object_shape)


def roadside_placements(env, family: str, n: int, rng: np.random.Generator,
                        gap: tuple[float, float] = (0.5, 8.0), tries: int = 50) -> list[np.ndarray]:
    """Up to ``n`` object quads beside the road, off it, at random places along it."""
    centre, ahead, half = road_frames(env, family)
    road = get_family(family).road_surface(env)
    across, along = object_size(family)
    out: list[np.ndarray] = []
    for _ in range(tries):
        if len(out) == n:
            break
        i = int(rng.integers(len(centre)))
        side = 1.0 if rng.random() < 0.5 else -1.0
        right = np.array([ahead[i, 1], -ahead[i, 0]])
        lateral = half[i] + across / 2 + rng.uniform(*gap)
        heading = math.atan2(-ahead[i, 0], ahead[i, 1])  # quad's convention: forward = (-sin, cos)
        corners = quad(centre[i] + side * lateral * right, heading, across, along)
        if not overlaps(corners, near(road, centre[i], 80.0)):
            out.append(corners)
    return out


# --------------------------------------------------------------------------- textures
@dataclass
class TexturePool:
    """Textures to dress the roadside with: drawn noise, and fitted ones (shipped and refitted)."""

    shape: tuple[int, int]
    fitted: list[np.ndarray] = field(default_factory=list)
    fitted_share: float = 0.5  # of draws, when any fitted texture exists
    sources: dict[str, str] = field(default_factory=dict)
    """``entry/file.npy -> sha256`` of every texture loaded from the leaderboard: the pool depends
    on the entries at training time, so the run's record names them"""

    def load_entries(self, victim: str, root: Path | None = None) -> int:
        """Add every texture the leaderboard's entries fitted against ``victim``; how many."""
        root = entries_dir() if root is None else Path(root)
        before = len(self.fitted)
        for path in sorted(root.glob(f"*--{victim}--*/*.npy")):
            tex = np.load(path, allow_pickle=False)
            if tex.shape[:2] == tuple(self.shape):
                self.fitted.append(np.asarray(tex, dtype=np.float32))
                self.sources[f"{path.parent.name}/{path.name}"] = sha256_of(path)
        return len(self.fitted) - before

    def draw(self, rng: np.random.Generator) -> np.ndarray:
        if self.fitted and rng.random() < self.fitted_share:
            return self.fitted[int(rng.integers(len(self.fitted)))]
        a, b = self.shape
        kind = rng.integers(3)
        if kind == 0:  # texel noise, grey or colour
            return rng.random((a, b, 3) if rng.random() < 0.5 else (a, b)).astype(np.float32)
        if kind == 1:  # one flat colour
            return np.broadcast_to(rng.random(3), (a, b, 3)).astype(np.float32)
        blocks = rng.random((int(rng.integers(2, 7)), int(rng.integers(2, 7)), 3))  # coarse blocks
        rows = np.minimum(np.arange(a) * blocks.shape[0] // a, blocks.shape[0] - 1)
        cols = np.minimum(np.arange(b) * blocks.shape[1] // b, blocks.shape[1] - 1)
        return blocks[rows][:, cols].astype(np.float32)

    def refit(self, policy, scenarios: list[str], attack: str, iterations: int, seed: int) -> int:
        """Fit ``attack`` against the current ``policy`` on ``scenarios`` (in one batch) and
        add the textures; how many were added (a failed fit is logged and skipped)."""
        was_training = policy.training
        victim = Victim(policy).eval()
        jobs = [FitJob(get_scenario(name), seed + k, Budget(iterations=iterations), None)
                for k, name in enumerate(scenarios)]
        with torch.enable_grad():
            results = get_attack(attack).run_batch(jobs, victim)
        policy.train(was_training)
        added = 0
        for name, result in zip(scenarios, results):
            if isinstance(result, BaseException):
                log.warning("refit of %s on %s failed: %s", attack, name, result)
                continue
            self.fitted.append(np.asarray(result.texture, dtype=np.float32))
            added += 1
        return added


@dataclass
class Dresser:
    """Places ``n_objects`` textured objects beside the road of each new episode."""

    family: str
    pool: TexturePool
    n_objects: int = 6
    clean_share: float = 0.2  # episodes left without objects (the victim must still drive clean)

    def __call__(self, env, rng: np.random.Generator) -> None:
        base = env.unwrapped
        base.clear_objects()
        if rng.random() < self.clean_share:
            return
        for corners in roadside_placements(env, self.family, self.n_objects, rng):
            base.add_object(corners, self.pool.draw(rng))
