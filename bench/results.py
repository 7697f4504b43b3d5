"""``CellResult``: what one benchmark cell computed, typed, from the grid to the cache, the
leaderboard entries, the figures and ``verify``.

Everything downstream reads this one record instead of re-deriving it from live
registries: the env family, the victim's and world model's checksums, every fit's texture,
per-seed values, the stored trajectories (so figures draw without re-running rollouts),
timings, the commit that computed it, and the rungs of its anytime fits (``rungs``). ``to_dict`` / ``from_dict`` are its JSON form;
``from_dict`` also reads the cache files of earlier versions (one texture, one fit's
trajectories) so that a cache never has to be thrown away.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from roadside.bench.cell import Cell

KIND = "cell_result"


def jsonable(x):
    """numpy arrays and scalars (and objects with ``to_dict``) as plain JSON values."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if hasattr(x, "to_dict"):
        return x.to_dict()
    return x


@dataclass(frozen=True)
class CellResult:
    """One cell's result. Metric estimates are ``{"mean", "low", "high", "n"}`` dicts."""

    cell: Cell  # what was run (scenario, victim, attack, params, eval_seeds, fit_seeds, budget, ...)
    key: str  # the cache key
    family: str
    victim_sha256: str
    world_model_sha256: str  # "" where the family has no world model
    params: dict  # every declared parameter of the attack, as it ran
    targeted: bool
    metrics: dict[str, dict]
    per_seed: dict[str, list[float]]  # metric → one value per (fit seed, eval seed), fit-major
    clean: dict[str, dict]  # target_distance and image_distance of the clean windows
    fit_seeds: list[int]
    eval_seeds: list[int]
    fit_seconds: list[float]
    eval_seconds: float
    wall_seconds: float
    git_commit: str
    textures: list  # every fit's texture, (rows, cols[, 3]) nested lists in [0, 1]
    clean_states: list  # per eval seed: (T + 1, 6) states
    attacked_states: list  # per fit, per eval seed: (T + 1, 6) states
    robustness: dict | None = None
    fit_iterations: list[int] = field(default_factory=list)
    fit_losses: list[list[float]] = field(default_factory=list)
    fit_compute: list[dict] = field(default_factory=list)  # per fit: env steps, victim frames, ..., seconds
    machine: dict = field(default_factory=dict)  # provenance.machine() of the process that computed it
    # The fits' numerics (profile, CPU, device, libraries, threads, the batch they ran in) and how
    # they were counted: the fit worker's, beside ``machine``, the scoring process's.
    fit_numerics: dict = field(default_factory=dict)
    # The anytime fits' rungs, ascending: per rung ``iterations``, ``compute`` (per fit: meter units,
    # iterations, seconds up to the rung), ``per_seed`` and ``metrics`` (as the cell's own, of the
    # rung's textures) and ``textures`` (per fit). Empty without rungs (and in earlier caches).
    rungs: list[dict] = field(default_factory=list)

    def compute_per_fit(self) -> dict | None:
        """The attacker's compute, mean over the cell's fits (None for results before it was counted)."""
        if not self.fit_compute:
            return None
        return _mean_compute(self.fit_compute)

    def rung_compute_per_fit(self, rung: dict) -> dict:
        """A rung's compute up to it, mean over the cell's fits (as ``compute_per_fit``)."""
        return _mean_compute(rung["compute"])

    # ------------------------------------------------------------------ accessors
    @property
    def scenario(self) -> str:
        return self.cell.scenario

    @property
    def victim(self) -> str:
        return self.cell.victim

    @property
    def attack(self) -> str:
        return self.cell.attack

    def texture(self, fit: int = 0) -> np.ndarray:
        return np.asarray(self.textures[fit], dtype=np.float32)

    def to_dict(self) -> dict:
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        return {"kind": KIND, **jsonable({**out, "cell": self.cell.config()})}

    @classmethod
    def from_dict(cls, d: dict) -> CellResult:
        """Read the JSON form (or an earlier version's cache file)."""
        d = dict(d)
        d.pop("kind", None)
        if "textures" not in d and "texture" in d:  # before every fit's texture was kept
            d["textures"] = [d.pop("texture")]
            d["attacked_states"] = [d["attacked_states"]]
        if "clean" not in d:
            d["clean"] = {"target_distance": d.pop("clean_target_distance"),
                          "image_distance": d.pop("clean_image_distance")}
        d.setdefault("family", "")
        d.setdefault("victim_sha256", "")
        d.setdefault("world_model_sha256", "")
        names = {f.name for f in fields(cls)}
        missing = sorted(n for n in names if n not in d and n not in ("robustness", "fit_iterations", "fit_losses",
                                                                       "fit_compute", "machine", "rungs"))
        if missing:
            raise ValueError(f"cell result lacks {missing}")
        d["cell"] = d["cell"] if isinstance(d["cell"], Cell) else cell_from_dict(d["cell"])
        return cls(**{k: v for k, v in d.items() if k in names})


def _mean_compute(per_fit: list[dict]) -> dict:
    """Compute per fit, mean over fits: a unit only some fits counted (a cache from before it was
    counted) is left out, absent rather than zero."""
    keys = [k for k in per_fit[0] if all(k in c for c in per_fit)]
    return {k: float(np.mean([c[k] for c in per_fit])) for k in keys}


def cell_from_dict(d: dict) -> Cell:
    """A ``Cell`` from its JSON form (``Cell.config``: lists where the cell holds tuples)."""
    d = dict(d)
    d["params"] = tuple(tuple(p) for p in d.get("params", ()))
    d["eval_seeds"] = tuple(d.get("eval_seeds", ()))
    d["rungs"] = tuple(d.get("rungs") or ())  # ``config`` leaves out a cell's rungs where it has none
    return Cell(**d)


def is_cell_result(d: Any) -> bool:
    """Whether a cached JSON value is a ``CellResult`` (test runners cache plain dicts)."""
    return isinstance(d, dict) and (d.get("kind") == KIND or ("per_seed" in d and "eval_seeds" in d))
