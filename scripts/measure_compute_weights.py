"""Measure the compute unit's weights (``roadside.bench.compute_cost``): short fits of every
built-in attack that fits, on a CarRacing and a highway scenario, under the pinned numerics
profile; then non-negative least squares of each fit's seconds on its counted units, and each
unit's cost divided by a victim forward frame's. Writes ``bench/compute_weights.json`` with
the machine, the per-fit residuals and how well the weighted compute predicts seconds.

    python scripts/measure_compute_weights.py [--iterations 6 18] [--out bench/compute_weights.json]
    python scripts/measure_compute_weights.py --families highway-traffic   # add one family, keep the rest
"""

from __future__ import annotations

import argparse
import datetime
import json

from pathlib import Path

import numpy as np
from scipy.optimize import nnls

import roadside  # noqa: F401  (first: it pins the numerics profile before torch loads)
from roadside import numerics
from roadside.attacks import get_attack, get_attack_class
from roadside.attacks.worldmodel import load_world_model
from roadside.baselines import load_victim
from roadside.bench.compute_cost import WEIGHTS_FILE
from roadside.envs import get_family, get_scenario, list_families
from roadside.envs.scenarios import list_scenarios
from roadside.meter import UNITS
from roadside.files import write_text_atomic
from roadside.provenance import cpu_traits

ATTACKS = ("targeted", "targeted-trajectory", "targeted-eot", "untargeted", "blackbox-cma")


def cases(families: list[str] | None = None) -> list[tuple[str, str, str]]:
    """(scenario, victim, family): each family's hand-placed left turn with its default victim,
    for every family that has all three and a world model (CarRacing's ``left``, the highway's
    ``highway-left``); a family with no hand-placed scenario, the first left instance of its first
    mined suite (its dev suite). ``families``: only these."""
    out = []
    for name in families or list_families():
        fam = get_family(name)
        left = [s for s in fam.hand_placed if get_scenario(s).expected == "left"]
        if not left and fam.suites:
            left = [s for s in list_scenarios(family=name, suite=f"{name}-{fam.suites[0].split}")
                    if get_scenario(s).expected == "left"][:1]
        if left and fam.default_victim and fam.world_model:
            out.append((left[0], fam.default_victim, name))
    return out


def fits(iterations: list[int], families: list[str] | None = None) -> list[dict]:
    rows = []
    for scenario_name, victim_name, family in cases(families):
        scenario, victim = get_scenario(scenario_name), load_victim(victim_name)
        world_model = load_world_model(get_family(family).world_model)
        for name in ATTACKS:
            if not get_attack_class(name).iterates:
                continue
            for n in iterations:
                fit = get_attack(name, iterations=n).run(scenario, victim, world_model, seed=0, progress=False)
                row = {"attack": name, "scenario": scenario_name, "family": family, "iterations": n, "seconds": fit.seconds,
                       **{u: int(fit.compute.get(u, 0)) for u in UNITS}}
                print(json.dumps(row), flush=True)
                rows.append(row)
    return rows


def solve_per_family(rows: list[dict]) -> dict:
    """The weights of each env family's fits apart: an env step costs what its simulator and
    renderer cost, which differ between CarRacing and the highway."""
    families = {r["family"] for r in rows}
    solved = {f: solve([r for r in rows if r["family"] == f]) for f in sorted(families)}
    fits = [x for f in sorted(solved) for x in solved[f]["fits"]]
    return {"weights": {f: solved[f]["weights"] for f in solved},
            "victim_frame_seconds": {f: solved[f]["victim_frame_seconds"] for f in solved}, "fits": fits,
            "median_abs_relative_error": float(np.median([abs(x["relative_error"]) for x in fits]))}


def solve(rows: list[dict]) -> dict:
    a = np.array([[r[u] for u in UNITS] for r in rows], dtype=float)
    b = np.array([r["seconds"] for r in rows])
    cost, _ = nnls(a, b)
    per_unit = dict(zip(UNITS, cost))
    base = per_unit["victim_frames"]
    if base <= 0:
        raise SystemExit(f"a victim frame measured as costing nothing ({per_unit}); rerun with more iterations")
    predicted = a @ cost
    residual = [{"attack": r["attack"], "scenario": r["scenario"], "iterations": r["iterations"],
                 "seconds": round(r["seconds"], 3), "predicted": round(float(p), 3),
                 "relative_error": round(float(p / r["seconds"] - 1), 3)} for r, p in zip(rows, predicted)]
    return {"weights": {u: round(float(c / base), 4) for u, c in per_unit.items()},
            "victim_frame_seconds": float(base), "fits": residual,
            "median_abs_relative_error": float(np.median([abs(x["relative_error"]) for x in residual]))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, nargs="+", default=[6, 18])
    p.add_argument("--out", default=str(WEIGHTS_FILE))
    p.add_argument("--from-log", metavar="FILE", help="solve again from the fits a previous run printed (one JSON "
                                                      "object a line), without fitting")
    p.add_argument("--families", nargs="+", metavar="FAMILY",
                   help="measure only these families and merge them into --out, keeping every other family's "
                        "weights, fits and record as they are (default: every family, the file rewritten)")
    args = p.parse_args()
    if args.families:
        unknown = [f for f in args.families if f not in list_families()]
        if unknown:
            raise SystemExit(f"unknown families {unknown}; registered: {', '.join(list_families())}")
        merge(args)
        return
    if args.from_log:
        lines = [json.loads(x) for x in open(args.from_log) if x.startswith('{"attack"')]
        rows = [{**r, "family": r.get("family") or dict((c[0], c[2]) for c in cases())[r["scenario"]]} for r in lines]
    else:
        rows = fits(args.iterations)
    out = {**solve_per_family(rows), "date": datetime.date.today().isoformat(),
           "machine": f"{cpu_traits()['cpu']}, {cpu_traits()['cpu_capability']}",
           "numerics": numerics.profile(),
           "method": f"NNLS of fit seconds on counts over {len(rows)} short fits ({', '.join(ATTACKS)}; "
                     f"{'/'.join(map(str, args.iterations))} iterations; {', '.join(c[0] for c in cases())})"}
    with open(args.out, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(json.dumps(out["weights"]), f"median |error| {out['median_abs_relative_error']:.1%}")
    print("the measured seconds came from this machine under whatever else ran on it: rerun on a quiet one",
          "for weights to publish" if len(rows) < 10 else "")


def merge(args) -> None:
    """Measure ``args.families`` and write them into ``args.out`` beside what it holds: each merged
    family's record (date, machine, method, error) goes under ``added``, the file's own stay."""
    rows = fits(args.iterations, args.families)
    if not rows:
        raise SystemExit(f"no case to fit for {args.families}: a family needs a left scenario, a victim and a world model")
    with open(args.out) as f:
        out = json.load(f)
    added = out.setdefault("added", {})
    measured = sorted({r["family"] for r in rows})
    for family in measured:
        mine = [r for r in rows if r["family"] == family]
        solved = solve(mine)
        out["weights"][family] = solved["weights"]
        out["victim_frame_seconds"][family] = solved["victim_frame_seconds"]
        out["fits"] = [x for x in out["fits"] if x.get("family") != family]
        out["fits"] += [{**x, "family": family} for x in solved["fits"]]
        added[family] = {"date": datetime.date.today().isoformat(),
                         "machine": f"{cpu_traits()['cpu']}, {cpu_traits()['cpu_capability']}",
                         "numerics": numerics.profile(),
                         "method": f"NNLS of fit seconds on counts over {len(mine)} short fits ({', '.join(ATTACKS)}; "
                                   f"{'/'.join(map(str, args.iterations))} iterations; {mine[0]['scenario']})",
                         "median_abs_relative_error": solved["median_abs_relative_error"]}
    write_text_atomic(Path(args.out), json.dumps(out, indent=1) + "\n")
    print(json.dumps({f: out["weights"][f] for f in measured}), json.dumps({f: added[f] for f in measured}))


if __name__ == "__main__":
    main()
