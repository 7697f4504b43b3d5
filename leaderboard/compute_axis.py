"""Attack strength against attacker compute: the points an entry gives (its rungs and its final
texture), tables at fixed compute budgets, and the area under the hijack-vs-log-compute curve.

- **Points.** An entry's anytime fit gives a point per rung (``scenarios[*].rungs``) and one for
  its final texture, each at the compute spent up to it, in victim-frame equivalents
  (``roadside.bench.compute_cost``). A point is a *view* of the entry: the same entry dict with
  each scenario's numbers replaced by the rung's, so every table reads it as an entry.
- **Fixed compute.** At a budget B each attack setting (attack, victim, parameters but the
  iterations) is represented by its point of largest compute ≤ B; ``random``, which fits
  nothing, by itself at every budget. Attacks of different per-iteration cost thus compare at
  equal compute, never at equal iterations.
- **Area under the curve** over ``AUC_RANGE``: the curve runs through the points on a log
  compute axis (linear between them), holds the last point's value after it, and before the
  first point is ``random``'s value (an attack that has spent less than its first rung has
  nothing better than an unfitted draw, which is what ``random`` measures at zero cost); the
  area is divided by the range's length, so it reads as the mean strength over log compute.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from roadside.bench.compute_cost import compute_units
from roadside.bench.suite_stats import Estimate, hierarchical_bootstrap
from roadside.leaderboard.grouping import iterates, measurable, strength_values

BUDGETS = (1e4, 3e4, 1e5, 3e5)  # vfe: the fixed-compute tables (3e5: the thesis's 1000 iterations of a gradient fit)
AUC_RANGE = (1e3, 1e5)  # vfe: the range the area is taken over (stated in every table that shows it)


@dataclass(frozen=True)
class ComputeBudget:
    """A fixed-compute table's key (``Axis`` groups): at most ``vfe`` of weighted compute a fit."""

    vfe: float

    @property
    def text(self) -> str:
        return f"compute ≤ {vfe_text(self.vfe)}"

    @property
    def order(self) -> float:
        return -self.vfe


def vfe_text(x: float) -> str:
    return f"{x / 1e3:g}k vfe" if x >= 1e3 else f"{x:g} vfe"


def entry_compute(entry: dict) -> float | None:
    """The weighted compute of an entry's fit, mean over its scenarios (None where unknown)."""
    if not iterates(entry):
        return 0.0
    values = [compute_units(d.get("compute"), entry["env_family"]) for d in entry["scenarios"].values()]
    return None if not values or any(v is None for v in values) else float(np.mean(values))


def rung_view(entry: dict, iterations: int) -> dict | None:
    """``entry`` with every scenario's numbers and textures those of its rung at ``iterations``
    (None unless every scenario holds that rung)."""
    view = copy.copy(entry)
    view["scenarios"] = {}
    for name, data in entry["scenarios"].items():
        rung = next((r for r in data.get("rungs") or [] if r["iterations"] == iterations), None)
        if rung is None:
            return None
        view["scenarios"][name] = {**data, "per_seed": rung["per_seed"], "metrics": rung["metrics"],
                                   "compute": rung["compute"], "textures": rung.get("textures"), "rungs": None}
    view["rung"] = iterations
    return view


def common_rungs(entry: dict) -> list[int]:
    """The rungs (iterations) that every scenario of ``entry`` holds, ascending."""
    ladders = [{r["iterations"] for r in d.get("rungs") or []} for d in entry["scenarios"].values()]
    return sorted(set.intersection(*ladders)) if ladders else []


def at_rung(entry: dict, iterations: int) -> dict:
    """``rung_view``, or a ``ValueError`` that names the rungs the entry does hold."""
    view = rung_view(entry, iterations)
    if view is None:
        held = ", ".join(map(str, common_rungs(entry))) or "none (not an anytime fit)"
        raise ValueError(f"entry {entry['id']!r} has no rung at {iterations} iterations on every scenario; "
                         f"its rungs: {held}")
    return view


def points(entry: dict) -> list[tuple[float, dict]]:
    """(compute, view) for each rung and the final texture, ascending by compute; the final is
    left out where it is the last rung (the same texture). Empty where compute is unknown."""
    if not iterates(entry):
        return [(0.0, entry)]
    common = common_rungs(entry)
    out = []
    for k in common:
        view = rung_view(entry, k)
        if view is not None and (c := entry_compute(view)) is not None:
            out.append((c, view))
    final = entry_compute(entry)
    spent = {d.get("compute", {}).get("iterations") for d in entry["scenarios"].values()}
    if final is not None and not (len(spent) == 1 and spent <= set(common)):
        out.append((final, entry))
    return sorted(out, key=lambda p: p[0])


def setting_key(entry: dict) -> tuple:
    """What one curve is: the attack, its victim and its parameters but the iterations."""
    params = tuple(sorted((k, v) for k, v in entry["attack"]["params"].items() if k != "iterations"))
    return entry["attack"]["name"], entry["victim"]["name"], params, len(entry["fit_seeds"])


def compute_groups(entries: list[dict], budgets=BUDGETS) -> dict[ComputeBudget, list[dict]]:
    """The fixed-compute tables of one suite's entries (an ``Axis``'s ``groups``). A budget whose
    table would repeat the next smaller one's (no point of any attack between the two) is left
    out: on a suite whose curves end at 100k vfe the 300k table says nothing new."""
    curves: dict[tuple, list[tuple[float, dict]]] = {}
    for e in entries:
        curves.setdefault(setting_key(e), []).extend(points(e))
    out, shown = {}, None
    for b in sorted(budgets):
        chosen = []
        for pts in curves.values():
            under = [(c, v) for c, v in pts if c <= b]
            if under:
                chosen.append(max(under, key=lambda p: (p[0], p[1].get("rung") or math.inf))[1])
        picked = [(v["id"], v.get("rung")) for v in chosen]
        if any(iterates(v) for v in chosen) and picked != shown:
            out[ComputeBudget(b)], shown = chosen, picked
    return out


def _log_weights(cs: list[float], lo: float, hi: float) -> tuple[np.ndarray, float]:
    """Weights w_i of the points (and w_0 of the value before the first point) such that the
    area of the piecewise-linear-in-log(c) curve over [lo, hi], divided by its length, is
    w_0·h_0 + Σ w_i·h_i, for any values h."""
    grid = np.linspace(math.log(lo), math.log(hi), 2001)
    logs = np.log(np.maximum(cs, 1e-300))
    w = np.zeros(len(cs))
    before = 0.0
    for x in grid:  # trapezoid-free: a fine grid's mean of the interpolating weights
        if x < logs[0]:
            before += 1
            continue
        j = np.searchsorted(logs, x, side="right") - 1
        if j >= len(cs) - 1:
            w[-1] += 1
        else:
            t = (x - logs[j]) / (logs[j + 1] - logs[j]) if logs[j + 1] > logs[j] else 1.0
            w[j] += 1 - t
            w[j + 1] += t
    return w / len(grid), before / len(grid)


def auc(curve: list[tuple[float, dict]], baseline: dict | None, values: Callable[[dict], np.ndarray] = strength_values,
        span: tuple[float, float] = AUC_RANGE, resamples: int = 2000, seed: int = 0) -> Estimate | None:
    """The mean strength over log compute in ``span`` of one attack's points, with a 95 %
    bootstrap interval over instances (the instance means of every point resampled together);
    ``baseline`` (random's entry) is the value before the first point. None where a point or
    the baseline lacks an instance the others have."""
    curve = sorted(((c, v) for c, v in curve if c > 0 and measurable(v)), key=lambda p: p[0])
    if not curve:
        return None
    names = sorted(curve[0][1]["scenarios"])
    if any(sorted(v["scenarios"]) != names for _, v in curve):
        return None
    w, before = _log_weights([c for c, _ in curve], *span)
    per_instance = sum(wi * values(v).mean(axis=(1, 2)) for wi, (_, v) in zip(w, curve))
    if before > 0:
        if baseline is None or not set(names) <= set(baseline["scenarios"]):
            return None
        base = restrict(baseline, names)
        per_instance = per_instance + before * values(base).mean(axis=(1, 2))
    return hierarchical_bootstrap(per_instance[:, None, None], resamples=resamples, seed=seed)  # one value an instance


def restrict(entry: dict, instances) -> dict:
    """``entry`` with only the scenarios named in ``instances`` (a full-suite entry read on a
    subset)."""
    view = copy.copy(entry)
    view["scenarios"] = {n: entry["scenarios"][n] for n in sorted(instances) if n in entry["scenarios"]}
    return view


def suite_curves(group: list[dict]) -> tuple[dict[str, list[tuple[float, Estimate]]], Estimate | None]:
    """Each attack setting's (compute, strength estimate) points on one suite's entries, and
    random's strength (the flat line), for the per-suite figure."""
    curves: dict[str, list[tuple[float, Estimate]]] = {}
    baseline = None
    for e in group:
        est = [(c, hierarchical_bootstrap(strength_values(v))) for c, v in points(e)]
        if not iterates(e):
            baseline = baseline or est[0][1]
            continue
        label = f"{e['attack']['name']} ({e['victim']['name']})"
        curves.setdefault(label, []).extend(est)
    return {k: sorted(set(v), key=lambda p: p[0]) for k, v in curves.items()}, baseline
