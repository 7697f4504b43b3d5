"""``verify``: re-run an entry from its own record and say, per scenario and metric, whether
its numbers come out bit for bit.

By default the stored textures are re-evaluated (minutes: no fitting); with ``refit`` the
attack is fitted again from the recorded seeds and parameters (hours at full budgets).
A victim or world model whose installed checksum differs from the entry's is named in a
warning, with what it means for the comparison.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from tqdm import tqdm

from roadside.baselines import load_victim
from roadside.bench.grid import Cell, victim_sha256, world_model_sha256
from roadside.bench.isolation import IsolatedRunner
from roadside.leaderboard.entries import Entry, read_entries
from roadside.leaderboard.record import same_numbers
from roadside.leaderboard.reevaluate import reevaluated
from roadside.paths import CHECKOUT_LEADERBOARD
from roadside.provenance import LIBRARY_KEYS, machine, recorded_profile

# Tolerances per metric: (relative, absolute). A number within max(rel·|stored|, abs) of the
# stored one is "within tolerance". They are sized from the measured spread of unpinned floats
# (``docs/fidelity.md``: all 51 shipped entries' textures re-evaluated with the native kernels
# of two machines and under the pinned profile, 16,260 starts): each covers the 99th percentile
# of the per-start gaps of its metric, so float noise passes and the closed loop's rare jumps to
# another trajectory (the last 1 %: up to 1.1 units of target distance) do not. They are for the
# cases the profile cannot pin: ``--numerics native``, another architecture (an ARM laptop),
# other library versions.
TOLERANCE: dict[str, tuple[float, float]] = {
    "action_error": (0.05, 1e-3),
    "change_of_value": (0.05, 0.5),
    "target_distance": (0.02, 0.05),
    "image_distance": (0.02, 2.0),
    "hijack_score": (0.05, 0.02),
    "off_road": (0.0, 0.0),  # a count of starts that left the road: equal or it differs
    "clean": (0.02, 0.05),
    "robustness": (0.02, 0.01),
}
DEFAULT_TOLERANCE = (0.05, 1e-3)
VERDICTS = ("bit for bit", "within tolerance", "differs")


def _metric_of(field: str) -> str:
    parts = field.split(".")
    if parts[0] == "rungs" and len(parts) > 2:  # rungs.<iterations>.per_seed.<metric>: the metric's tolerance
        return _metric_of(".".join(parts[2:]))
    return parts[0] if parts[0] in ("clean", "robustness") else parts[1] if len(parts) > 1 else parts[0]


def _pair_gap(x: float, y: float) -> float:
    """|x − y|, with NaN (or null, JSON's spelling of it) equal to itself and infinitely far
    from any number."""
    if x == y or (x != x and y != y):
        return 0.0
    return abs(x - y) if x == x and y == y else float("inf")


def _same(a, b) -> bool:
    """Equal as flat lists of numbers, with NaN equal to itself (record's comparison)."""
    return same_numbers(_floats(a), _floats(b))


def _floats(x) -> list[float]:
    if isinstance(x, (list, tuple)):
        return [v for item in x for v in _floats(item)]
    return [float("nan") if x is None else float(x)]


@dataclass(frozen=True)
class Check:
    """One stored field of one scenario (``per_seed.action_error``, ``metrics.hijack_score.low``,
    ``clean.target_distance.mean``, ``robustness.relative_loss``) against its re-computation."""

    scenario: str
    field: str
    stored: list[float]
    now: list[float]

    @property
    def metric(self) -> str:
        return _metric_of(self.field)

    @property
    def same(self) -> bool:
        return _same(self.stored, self.now)

    @property
    def tolerance(self) -> tuple[float, float]:
        return TOLERANCE.get(self.metric, DEFAULT_TOLERANCE)

    @property
    def gap(self) -> float:
        """The largest |stored − now| (inf where one is NaN and the other not, or lengths differ)."""
        a, b = _floats(self.stored), _floats(self.now)
        if len(a) != len(b):
            return float("inf")
        return max((_pair_gap(x, y) for x, y in zip(a, b)), default=0.0)

    @property
    def verdict(self) -> str:
        if self.same:
            return "bit for bit"
        rel, absolute = self.tolerance
        a, b = _floats(self.stored), _floats(self.now)
        if len(a) == len(b) and all((g := _pair_gap(x, y)) == 0.0 or g <= max(rel * abs(x), absolute)
                                    for x, y in zip(a, b)):
            return "within tolerance"
        return "differs"


@dataclass(frozen=True)
class RefitCheck(Check):
    """A refit's estimate against the entry's interval: a refit amplifies float noise through
    hundreds of optimiser steps, so its verdict is whether its mean falls inside the entry's
    95% interval (``stored`` = [low, high]), not bit-identity. With one fit, that interval
    covers the evaluation starts only, and the verdict says so."""

    fits: int = 1
    identical: bool = False  # the refit's per-start values are the entry's, bit for bit
    spread: float = 0.0  # one-fit entries: how far a fit's mean lies from its entry's (measured)

    @property
    def same(self) -> bool:
        return self.identical

    @property
    def gap(self) -> float:
        low, high = _floats(self.stored)
        x = _floats(self.now)[0]
        return 0.0 if low <= x <= high else min(abs(x - low), abs(x - high))

    @property
    def verdict(self) -> str:
        if self.same:
            return "bit for bit"
        rel, absolute = self.tolerance
        low, high = _floats(self.stored)
        x = _floats(self.now)[0]
        slack = max(rel * max(abs(low), abs(high)), absolute, self.spread if self.fits == 1 else 0.0)
        return "within tolerance" if low - slack <= x <= high + slack else "differs"


def refit_spread(entries: list[dict]) -> dict[str, float]:
    """How far one fit's mean lies from the mean over its entry's fits, per metric: the largest
    such gap over every scenario of the shipped entries that hold several fits of an iterating
    attack. A one-fit entry's interval covers its starts only; a refit of it is compared with
    this measured spread instead (``verify --refit``)."""
    out: dict[str, float] = {}
    for e in entries:
        fits = len(e["fit_seeds"])
        if fits < 2 or "iterations" not in e["attack"]["params"]:
            continue
        for sc in e["scenarios"].values():
            for m, vals in sc["per_seed"].items():
                n = len(e["eval_seeds"])  # per_seed is fit-major: fit k's starts are [k·n, (k+1)·n)
                per_fit = [_floats(vals)[k * n:(k + 1) * n] for k in range(fits)]
                means = [sum(v) / len(v) for v in per_fit if v and all(x == x for x in v)]
                if len(means) == fits:
                    centre = sum(means) / fits
                    out[m] = max(out.get(m, 0.0), max(abs(x - centre) for x in means))
    return out


@lru_cache(maxsize=1)
def _shipped_refit_spread() -> dict[str, float]:
    """``refit_spread`` of the shipped entries, read (and their textures checked) once a process,
    not once an entry of ``verify --all --refit``."""
    return refit_spread(read_entries(CHECKOUT_LEADERBOARD / "entries")[0])


@dataclass
class Report:
    entry: str
    mode: str  # "re-evaluation" | "refit"
    checks: list[Check] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    machines: str = ""  # one line: the recording machine against this one, where they differ

    @property
    def reproduced(self) -> bool:
        """Every number bit for bit."""
        return bool(self.checks) and all(c.same for c in self.checks)

    @property
    def verdict(self) -> str:
        """The worst verdict over the checks: exit 0 for the first two, 1 for ``differs``."""
        if not self.checks:
            return "differs"
        return max((c.verdict for c in self.checks), key=VERDICTS.index)

    @property
    def passed(self) -> bool:
        return self.verdict != "differs"

    def lines(self) -> list[str]:
        """A line per (metric, verdict) over the scenarios, the fields that are not bit for bit
        with their gap and tolerance, and a summary."""
        out = [self.machines] if self.machines else []
        out += [f"warning: {w}" for w in self.warnings]
        by: dict[tuple[str, str], list[Check]] = {}
        for c in self.checks:
            by.setdefault((c.metric, c.verdict), []).append(c)
        for (metric, verdict), checks in sorted(by.items(), key=lambda kv: (kv[0][0], VERDICTS.index(kv[0][1]))):
            names = sorted({c.scenario for c in checks})
            where = ", ".join(names[:3]) + (f", ... ({len(names)} scenarios)" if len(names) > 3 else "")
            if verdict == "bit for bit":
                out.append(f"{metric:16s} bit for bit       {len(checks)} fields ({where})")
                continue
            rel, absolute = checks[0].tolerance
            label = "within tolerance" if verdict == "within tolerance" else "DIFFERS         "
            out.append(f"{metric:16s} {label}  {len(checks)} fields, max |Δ| {max(c.gap for c in checks):.3g} "
                       f"(tolerance: {rel:g} relative or {absolute:g} absolute)")
            for c in sorted(checks, key=lambda c: -c.gap)[:5]:
                out.append(f"    {c.scenario} {c.field}: stored {_short(c.stored)}, now {_short(c.now)}")
        counts = {v: sum(c.verdict == v for c in self.checks) for v in VERDICTS}
        summary = {"bit for bit": "reproduces every number bit for bit",
                   "within tolerance": "reproduces within tolerance (not bit for bit)",
                   "differs": "does NOT reproduce"}[self.verdict]
        out.append(f"{self.entry}: {self.mode} {summary} ({counts['bit for bit']} bit for bit, "
                   f"{counts['within tolerance']} within tolerance, {counts['differs']} differ, "
                   f"of {len(self.checks)} fields)")
        return out


def _short(values: list) -> str:
    v = _floats(values)
    return repr(v[0]) if len(v) == 1 else f"[{', '.join(repr(x) for x in v[:3])}{', ...' if len(v) > 3 else ''}]"


def compare_scenario(name: str, stored: dict, now: dict) -> list[Check]:
    """Every number ``now`` recomputed that ``stored`` holds: per-start values, estimates,
    the clean drive, the robustness grid."""
    checks = []
    for m, vals in now.get("per_seed", {}).items():
        if m in stored.get("per_seed", {}):
            checks.append(Check(name, f"per_seed.{m}", list(stored["per_seed"][m]), list(vals)))
    for group in ("metrics", "clean"):
        for m, est in now.get(group, {}).items():
            old = stored.get(group, {}).get(m)
            if old is not None:
                for k in ("mean", "low", "high", "n"):
                    checks.append(Check(name, f"{group}.{m}.{k}", [old.get(k)], [est.get(k)]))
    grid, old = now.get("robustness"), stored.get("robustness")
    if grid and old:
        for k in ("relative_loss", "summary", "loss_at_placement"):
            if k in old:
                checks.append(Check(name, f"robustness.{k}", _floats(old[k]), _floats(grid[k])))
    held = {r["iterations"]: r for r in stored.get("rungs") or []}
    for rung in now.get("rungs") or []:  # each rung's numbers, as the scenario's (rungs.<iterations>.…)
        if rung["iterations"] in held:
            checks += [dataclasses.replace(c, field=f"rungs.{rung['iterations']}.{c.field}")
                       for c in compare_scenario(name, {k: held[rung["iterations"]].get(k) or {}
                                                        for k in ("per_seed", "metrics")},
                                                 {k: rung.get(k) or {} for k in ("per_seed", "metrics")})]
    return checks


def _checksum_warnings(entry: dict) -> list[str]:
    warnings = []
    victim = entry["victim"]["name"]
    installed = victim_sha256(victim)
    if installed != entry["victim"]["sha256"]:
        warnings.append(f"victim {victim!r} installed has sha256 {installed}, the entry was measured on "
                        f"{entry['victim']['sha256']}: differences below may come from the weights, not the code")
    recorded = (entry.get("world_model") or {}).get("sha256")
    if recorded is not None:
        any_scenario = next(iter(entry["scenarios"]))
        now = world_model_sha256(any_scenario)
        if now != recorded:
            warnings.append(f"the world model installed has sha256 {now!r}, the entry was fitted with {recorded!r}: "
                            "a refit may differ for that reason")
    return warnings + _machine_warnings(entry)


TRAITS = ("numerics", "torch_cpu_capability") + LIBRARY_KEYS


def _trait(on: dict, t: str):
    return recorded_profile(on) if t == "numerics" else on.get(t)


def _machine_warnings(entry: dict) -> list[str]:
    """Name the scenarios recorded on a machine whose floats may differ from this one's: another
    numerics profile, another ATen capability, other library versions."""
    here = machine()
    elsewhere: dict[str, list[str]] = {}
    for name, sc in entry["scenarios"].items():
        on = sc.get("computed_on") or {}
        gaps = [f"{t} {_trait(on, t)} (here {_trait(here, t)})" for t in TRAITS
                if t in on and _trait(on, t) != _trait(here, t)]
        if gaps:
            elsewhere.setdefault(", ".join(gaps), []).append(name)
    return [f"{len(names)} scenarios were computed with {gap}: their floats may differ here for that reason "
            f"({', '.join(sorted(names)[:3])}{', ...' if len(names) > 3 else ''})" for gap, names in elsewhere.items()]


def _describe(on: dict | None) -> str:
    if not on:
        return "unknown (not recorded then)"
    capability = on.get("cpu_capability") or on.get("torch_cpu_capability", "?")
    return f"{on.get('cpu', '?')}, {capability}, numerics {recorded_profile(on)}"


def machines_line(entry: dict) -> str:
    """One line saying, where it differs or is unknown, which machine recorded the entry and
    which one this is (CPU capability and numerics profile of both)."""
    here = machine()
    recorded = {_describe(sc.get("computed_on")) for sc in entry["scenarios"].values()}
    mine = _describe(here)
    if recorded == {mine}:
        return ""
    return f"recorded on: {' | '.join(sorted(recorded))}; here: {mine}"


def verify_entry(entry: dict, entries_dir: Path, refit: bool = False, scenarios: list[str] | None = None,
                 progress: bool = False) -> Report:
    """Re-run ``entry`` (re-evaluating its stored textures, or refitting) and compare every
    number it stores."""
    entry = entry.to_dict() if isinstance(entry, Entry) else entry

    chosen = list(entry["scenarios"]) if not scenarios else scenarios
    unknown = [s for s in chosen if s not in entry["scenarios"]]
    if unknown:
        raise ValueError(f"scenarios {unknown} are not in entry {entry['id']!r}; it has {list(entry['scenarios'])}")
    report = Report(entry["id"], "refit" if refit else "re-evaluation", warnings=_checksum_warnings(entry),
                    machines=machines_line({**entry, "scenarios": {n: entry["scenarios"][n] for n in chosen}}))
    victim = load_victim(entry["victim"]["name"])
    spread: dict[str, float] = {}
    if refit and len(entry["fit_seeds"]) == 1:
        spread = _shipped_refit_spread()
        report.warnings.append("one fit recorded: its interval covers the evaluation starts only, so the refit is "
                               "also allowed the spread of one fit's mean measured on the shipped entries with "
                               "several fits (" + ", ".join(f"{m} ±{v:.3g}" for m, v in sorted(spread.items())) + ")")
    if progress:
        chosen = tqdm(chosen, desc=f"verify {entry['id'][:40]}", unit="scenario", leave=False)
    for name in chosen:
        sc = entry["scenarios"][name]
        if refit:
            res = _refit(entry, name)
            report.checks += [RefitCheck(name, f"metrics.{m}.mean", [est["low"], est["high"]],
                                         [res.metrics[m]["mean"]], len(entry["fit_seeds"]),
                                         _same(sc["per_seed"].get(m, []), res.per_seed.get(m, [])),
                                         spread.get(m, 0.0))
                              for m, est in sc["metrics"].items() if m in res.metrics]
            held = {r["iterations"]: r for r in sc.get("rungs") or []}
            for rung in res.rungs:  # the refit's rungs (``Cell.from_entry`` asks for the entry's)
                old = held.get(rung["iterations"])
                report.checks += [RefitCheck(name, f"rungs.{rung['iterations']}.metrics.{m}.mean",
                                             [est["low"], est["high"]], [rung["metrics"][m]["mean"]],
                                             len(entry["fit_seeds"]),
                                             _same(old["per_seed"].get(m, []), rung["per_seed"].get(m, [])),
                                             spread.get(m, 0.0))
                                  for m, est in (old or {}).get("metrics", {}).items() if m in rung["metrics"]]
        else:
            report.checks += compare_scenario(name, sc, reevaluated(entry, name, entries_dir, victim))
    return report


def _refit(entry: dict, scenario: str):
    """Fit the scenario again as the entry recorded it: its attack parameters, seeds and budget
    (``Cell.from_entry``), in a fit worker, scored by a referee (``bench/isolation.py``), as
    ``roadside bench`` fits: this process imports no attack code."""
    return refit_cell(Cell.from_entry(entry, scenario))


refit_cell = IsolatedRunner()  # a refit's runner: a fit worker, then a referee (no fit cache)
