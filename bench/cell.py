"""A benchmark cell: one (scenario, victim, attack with parameters) evaluation, and its cache key.

The key is made of the cell's settings, the checksums of the weights it uses, the code's
commit and the numerics profile, so a cached result is only ever served to the code and the
numerics that computed it. ``Cell.from_entry`` rebuilds the cell behind a leaderboard entry's
scenario (``verify --refit``); ``Cell.limits`` is the entry's budget; ``Cell.ladder`` the rungs
of its anytime fit that its budget reaches (in the key only where there are any, so a cell
without rungs keeps the key it always had).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from roadside import __version__, numerics, provenance
from roadside.attacks import RUNGS, Limits
from roadside.attacks.card import attack_card
from roadside.attacks.descent import check_rungs
from roadside.attacks.worldmodel.load import _index as wm_index
from roadside.baselines.zoo import get_entry
from roadside.envs.scenarios import get_scenario

if TYPE_CHECKING:
    from roadside.attacks import Limits


@dataclass(frozen=True)
class Cell:
    scenario: str
    victim: str
    attack: str
    params: tuple = ()  # sorted (name, value) pairs: cells are hashable and order-free
    eval_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    fit_seeds: int | None = None  # None: the attack's own default (10 for random)
    iterations: int = 1000
    robustness_grid: int = 0
    budget_seconds: float | None = None  # None: unlimited
    budget_victim_frames: int | None = None  # None: unlimited
    # The anytime fit's ladder [iterations]; None or (): none. Kept as the rungs the fits reach.
    rungs: tuple[int, ...] | None = RUNGS

    def config(self) -> dict:
        """The cell's fields, without the budget limits that are unset and with the rungs its
        fits reach (``ladder``) in place of the ladder asked for, none where there are none (so a
        cell without them keeps the key it always had, and ladders that differ only past the
        budget share the cell)."""
        d = asdict(self)
        for k in ("budget_seconds", "budget_victim_frames"):
            if d[k] is None:
                d.pop(k)
        if self.rungs:
            d["rungs"] = list(self.rungs)
        else:
            d.pop("rungs")
        return d

    def __post_init__(self):
        # The rungs the cell's fits reach: those of the ladder within the iterations the attack
        # runs (its own ``iterations`` under the cell's); none for an attack that does not iterate.
        # So cells whose ladders differ only past their budget are one cell (one key, one result).
        rungs = check_rungs(self.rungs)
        own = _own_iterations(self.attack, dict(self.params))
        total = 0 if own is None else min(own, int(self.iterations))
        object.__setattr__(self, "rungs", tuple(r for r in rungs if r <= total))

    def ladder(self) -> tuple[int, ...]:
        """The rungs this cell's fits reach (``rungs``, as ``__post_init__`` leaves it)."""
        return self.rungs

    @classmethod
    def from_entry(cls, entry: dict, scenario: str) -> Cell:
        """The cell that recorded ``scenario`` of a leaderboard entry: its attack parameters,
        evaluation seeds, number of fits, compute budget (``Limits``: iterations, seconds,
        victim frames) and the rungs it recorded (none for an entry from before rungs), so a
        refit runs what the entry ran (``verify --refit``)."""
        attack, params = entry["attack"]["name"], dict(entry["attack"]["params"])
        limits = Limits.from_record(entry.get("budget"))
        fits = len(entry["fit_seeds"])
        own = int(attack_card(attack).fit_seeds)
        return cls(scenario, entry["victim"]["name"], attack, tuple(sorted(params.items())),
                   tuple(int(s) for s in entry["eval_seeds"]), None if fits == own else fits,
                   limits.iterations or _own_iterations(attack, params) or cls.iterations, 0, limits.seconds,
                   None if limits.victim_frames is None else int(limits.victim_frames),
                   tuple(int(r["iterations"]) for r in _recorded(entry, scenario).get("rungs") or ()))

    def limits(self) -> Limits:
        """The limits that cut this cell's attack short of its own (the entry's ``budget``):
        seconds, victim frames, and iterations when ``--iterations`` is below the attack's own
        ``iterations`` (a run at the defaults has none, so its entry id is what it always was)."""
        own = _own_iterations(self.attack, dict(self.params))
        return Limits(iterations=int(self.iterations) if own is not None and self.iterations < own else None,
                      seconds=self.budget_seconds, victim_frames=self.budget_victim_frames)

    def budget(self):
        """What the attack may spend: this cell's iterations under its seconds and frame limits."""
        return Limits(seconds=self.budget_seconds, victim_frames=self.budget_victim_frames).budget(self.iterations)

    def key(self) -> str:
        """The cache key: the cell's settings, the weights' checksums, the code (commit, and a
        digest of uncommitted changes) and the numerics profile, so that a warm cache never
        serves cells that other code or other numerics computed."""
        blob = json.dumps({**self.config(), "version": __version__, "weights": _weights_digest(self),
                           "code": provenance.code_version(), "numerics": numerics.profile(),
                           "fit_numerics": numerics.fit_profile()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def fit_key(self) -> str:
        """The key of the cell's fits alone (the fit cache, ``bench/isolation.py``): what decides
        its textures — settings, weights, code and the fits' numerics, not the score's."""
        blob = json.dumps({**self.config(), "version": __version__, "weights": _weights_digest(self),
                           "code": provenance.code_version(), "fit_numerics": numerics.fit_profile(),
                           "kind": "fit"}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _recorded(entry: dict, scenario: str) -> dict:
    """What the entry holds of ``scenario`` (nothing, where it holds none)."""
    return (entry.get("scenarios") or {}).get(scenario) or {}


def _own_iterations(attack: str, params: dict) -> int | None:
    """The iterations an attack runs unless cut short: its ``iterations`` parameter as given,
    else its declared default; ``None`` for an attack that does not iterate (or is unknown)."""
    try:
        card = attack_card(attack)
    except KeyError:
        return None
    return card.own_iterations(params)  # an attack may iterate with no count of its own: None


def _weights_digest(cell: Cell) -> dict:
    return {"victim": victim_sha256(cell.victim), "world_model": world_model_sha256(cell.scenario)}


def victim_sha256(victim: str) -> str:
    return get_entry(victim).sha256


def world_model_sha256(scenario: str) -> str:
    """The sha256 of the world model of the scenario's family ("" where it has none)."""
    name = get_scenario(scenario).family_spec.world_model
    return wm_index().get(name, {}).get("sha256", "") if name else ""
