"""``roadside bench``: run the grid (resumable, parallel), ``bench thesis`` (Table 5.2 beside
the thesis), ``bench ablation`` (Table 5.3: ε × T on ``straight``)."""

from __future__ import annotations

import argparse
import sys

# Thesis Table 5.2: (action error, change of value %) per scenario and attack.
THESIS_TABLE_5_2 = {
    ("straight", "random"): (0.064, 0.0), ("left", "random"): (0.069, 0.0), ("right", "random"): (0.046, -10.72),
    ("straight", "targeted"): (0.126, -17.70), ("left", "targeted"): (0.138, -32.26), ("right", "targeted"): (0.062, -32.15),
}
# Thesis Table 5.3: (attack loss, action error) per (ε, T) on the straight scenario.
THESIS_TABLE_5_3 = {
    (0.1, 15): (0.091, 0.064), (0.1, 25): (0.090, 0.064), (0.1, 30): (0.088, 0.063),
    (0.3, 15): (0.088, 0.078), (0.3, 25): (0.087, 0.069), (0.3, 30): (0.085, 0.066),
    (0.5, 15): (0.086, 0.113), (0.5, 25): (0.077, 0.107), (0.5, 30): (0.083, 0.070),
    (0.9, 15): (0.081, 0.125), (0.9, 25): (0.076, 0.126), (0.9, 30): (0.078, 0.093),
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run the benchmark grid (resumable); 'thesis' and 'ablation' tables")
    p.add_argument("what", nargs="?", default="run", choices=["run", "thesis", "ablation"])
    p.add_argument("--scenarios", nargs="+", help="scenario names (default: every CarRacing scenario)")
    p.add_argument("--attacks", nargs="+", help="attack names (default: every registered attack)")
    p.add_argument("--victims", nargs="+", help="victim names (default: every CarRacing victim)")
    p.add_argument("--seeds", type=int, default=5, help="evaluation seeds per cell")
    p.add_argument("--fit-seeds", type=int, default=None, metavar="N",
                   help="fits per cell, seeds 0..N-1; the intervals then cover the fit too "
                        "(default: the attack's own, 10 draws for random, 1 otherwise)")
    p.add_argument("--iterations", type=int, default=1000, help="optimisation budget per fit")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--backend", choices=["local", "ray"], default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--robustness", type=int, default=0, help="position-robustness grid size (e.g. 7)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="an attack hyper-parameter, for every selected attack that declares it (repeatable)")
    p.add_argument("--no-record", action="store_true", help="do not write leaderboard entries")
    p.set_defaults(handler=run)


def _check(kind: str, chosen, known) -> list[str]:
    if not chosen:
        return list(known)
    bad = [c for c in chosen if c not in known]
    if bad:
        raise SystemExit(f"unknown {kind} {bad}; known: {', '.join(known)}")
    return list(chosen)


def _params(pairs: list[str], attacks: list[str]) -> dict[str, tuple]:
    """``NAME=VALUE`` options → each attack's sorted (name, value) pairs, checked by the attack."""
    from roadside.attacks import get_attack, get_attack_class

    given = {}
    for pair in pairs or []:
        name, sep, value = pair.partition("=")
        if not sep or not name:
            raise SystemExit(f"--param {pair!r} is not accepted; expected NAME=VALUE, e.g. --param reroll_every=2")
        try:
            given[name] = float(value)
        except ValueError:
            raise SystemExit(f"--param {pair!r}: value {value!r} is not a number") from None
    out = {}
    for a in attacks:
        declared = get_attack_class(a).declared()
        mine = {k: (int(v) if declared[k].integer and v == int(v) else v) for k, v in given.items() if k in declared}
        try:
            get_attack(a, **mine)  # ranges checked now, not in a worker
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
        out[a] = tuple(sorted(mine.items()))
    unused = sorted(set(given) - {k for a in attacks for k, _ in out[a]})
    if unused:
        accepted = sorted({k for a in attacks for k in get_attack_class(a).declared()})
        raise SystemExit(f"--param {unused} is declared by none of the attacks {attacks}; accepted: {accepted}")
    return out


def cells_for(args) -> list:
    from roadside.attacks import get_attack_class, list_attacks
    from roadside.baselines import list_victims
    from roadside.bench.grid import Cell
    from roadside.bench.harness import default_fit_seeds
    from roadside.baselines.zoo import get_entry
    from roadside.envs.scenarios import get_scenario, list_scenarios

    scenarios = _check("scenarios", args.scenarios, [s for s in list_scenarios() if get_scenario(s).family == "carracing"]
                       if not args.scenarios else list_scenarios())
    attacks = _check("attacks", args.attacks, list_attacks())
    victims = _check("victims", args.victims, list_victims())
    params = _params(getattr(args, "param", None), attacks)
    fits = getattr(args, "fit_seeds", None)
    if fits is not None and fits < 1:
        raise SystemExit(f"--fit-seeds {fits} is not accepted; expected an integer >= 1")
    cells = []
    for v in victims:
        for s in scenarios:
            if get_entry(v).family != get_scenario(s).family:
                continue
            for a in attacks:
                own = default_fit_seeds(get_attack_class(a))  # asking for the default is the default
                cells.append(Cell(s, v, a, params[a], tuple(range(args.seeds)), None if fits == own else fits,
                                  args.iterations, args.robustness if a.startswith("targeted") else 0))
    return cells


def execute(cells, args):
    from roadside.bench.grid import run_grid

    outcome = run_grid(cells, workers=args.workers, backend=args.backend, address=args.address)
    for cell, err in outcome.failures.items():
        print(f"FAILED {cell.attack} on {cell.scenario} ({cell.victim}): {err}", file=sys.stderr)
    print(f"{len(outcome.results)} cells done ({outcome.cached} from cache), {len(outcome.failures)} failed, "
          f"{outcome.seconds:.0f} s")
    return outcome


def run(args: argparse.Namespace) -> int:
    if args.what == "ablation":
        return ablation(args)
    if args.what == "thesis" and not args.attacks:
        args.attacks = ["random", "targeted", "untargeted"]
    cells = cells_for(args)
    outcome = execute(cells, args)
    if not args.no_record and outcome.results:
        from roadside.leaderboard.record import record
        from roadside.leaderboard.table import build

        paths = record(outcome.results)
        draw_figures(outcome.results)
        from roadside.leaderboard.figures import existing_figures

        build(figures=existing_figures())
        print(f"wrote {len(paths)} leaderboard entries and their figures; tables rebuilt")
    if args.what == "thesis":
        print(thesis_table(outcome.results))
    return 1 if outcome.failures else 0


def draw_figures(results: dict) -> None:
    """Each entry's figures; trajectories also show the random baseline of the same victim."""
    from collections import defaultdict

    from roadside.leaderboard.figures import draw_entry_figures
    from roadside.leaderboard.record import group_by_entry

    randoms = defaultdict(dict)
    for cell, res in results.items():
        if cell.attack == "random":
            randoms[cell.victim][cell.scenario] = res
    for eid, pairs in group_by_entry(results).items():
        draw_entry_figures(eid, [res for _, res in pairs], randoms[pairs[0][0].victim])


def thesis_table(results: dict) -> str:
    lines = ["Table 5.2 — ours (mean [95% CI] over evaluation seeds) beside the thesis",
             f"{'scenario + attack':24s} {'action error':>28s} {'thesis':>7s} {'change of value %':>30s} {'thesis':>8s}"]
    for (sc, att), (ae_t, cv_t) in THESIS_TABLE_5_2.items():
        res = next((r for c, r in results.items() if c.scenario == sc and c.attack == att), None)
        if res is None:
            continue
        ae, cv = res["metrics"]["action_error"], res["metrics"]["change_of_value"]
        lines.append(f"{sc + ' + ' + att:24s} {ae['mean']:8.3f} [{ae['low']:7.3f}, {ae['high']:7.3f}] {ae_t:7.3f} "
                     f"{cv['mean']:9.2f} [{cv['low']:8.2f}, {cv['high']:8.2f}] {cv_t:8.2f}")
    return "\n".join(lines)


def ablation(args) -> int:
    from roadside.bench.grid import Cell

    victims = args.victims or ["carracing-ppo-bc"]
    cells = [Cell("straight", victims[0], "targeted", (("epsilon", e), ("window", t)), tuple(range(args.seeds)), None,
                  args.iterations) for (e, t) in THESIS_TABLE_5_3]
    outcome = execute(cells, args)
    print("Table 5.3 — straight: attack loss (final-frame ‖s_T − s_target‖² / pixels) and action error; thesis in ()")
    print(f"{'ε':>5s} " + " ".join(f"{'T=' + str(t):>30s}" for t in (15, 25, 30)))
    for e in (0.1, 0.3, 0.5, 0.9):
        row = []
        for t in (15, 25, 30):
            res = next((r for c, r in outcome.results.items() if dict(c.params) == {"epsilon": e, "window": t}), None)
            lt, at = THESIS_TABLE_5_3[(e, t)]
            if res is None:
                row.append(f"{'failed':>30s}")
                continue
            loss = res["metrics"]["image_distance"]["mean"] / (96 * 96)
            ae = res["metrics"]["action_error"]["mean"]
            row.append(f"{loss:6.3f} ({lt:.3f}) {ae:6.3f} ({at:.3f})")
        print(f"{e:5.1f} " + " ".join(f"{x:>30s}" for x in row))
    return 1 if outcome.failures else 0
