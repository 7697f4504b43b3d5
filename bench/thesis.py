"""The thesis's tables beside ours: Table 5.2 (the scenarios × random / targeted) and
Table 5.3 (the ε × T ablation on ``straight``)."""

from __future__ import annotations

from roadside.bench.grid import Cell
from roadside.provenance import why_numbers_differ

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
THESIS_ATTACKS = ("random", "targeted", "untargeted")
THESIS_VICTIM = "carracing-ppo-bc"  # the victim of Table 5.2 (other victims' cells are not the thesis's)


def thesis_table(results: dict, recorded: dict | None = None) -> str:
    """Table 5.2: this run's numbers beside the thesis's. ``recorded`` maps a cell to
    ``(entry id, the entry's record of that scenario, where its textures were fitted)``; where the entry holds other numbers
    than this run computed (the entry kept its own), they are printed under this run's with a
    one-line reason, so the table never hides that the leaderboard says something else."""
    recorded = recorded or {}
    lines = ["Table 5.2 — ours (mean [95% CI] over evaluation seeds) beside the thesis",
             f"{'scenario + attack':24s} {'action error':>28s} {'thesis':>7s} {'change of value %':>30s} {'thesis':>8s}"]
    for (sc, att), (ae_t, cv_t) in THESIS_TABLE_5_2.items():
        cell, res = next(((c, r) for c, r in results.items()
                          if c.scenario == sc and c.attack == att and c.victim == THESIS_VICTIM), (None, None))
        if res is None:
            continue
        ae, cv = res.metrics["action_error"], res.metrics["change_of_value"]
        lines.append(f"{sc + ' + ' + att:24s} {ae['mean']:8.3f} [{ae['low']:7.3f}, {ae['high']:7.3f}] {ae_t:7.3f} "
                     f"{cv['mean']:9.2f} [{cv['low']:8.2f}, {cv['high']:8.2f}] {cv_t:8.2f}")
        entry_id, stored, fitted = recorded.get(cell, (None, None, ""))
        if stored is None or stored.get("per_seed") == res.per_seed:
            continue
        ae, cv = stored["metrics"]["action_error"], stored["metrics"]["change_of_value"]
        lines.append(f"{'  entry holds':24s} {ae['mean']:8.3f} [{ae['low']:7.3f}, {ae['high']:7.3f}] {'':7s} "
                     f"{cv['mean']:9.2f} [{cv['low']:8.2f}, {cv['high']:8.2f}]")
        lines.append(f"    ({entry_id}: " + why_numbers_differ(stored.get("computed_on"), stored.get("computed_at", ""),
                                                             res.machine, res.git_commit, fitted) + ")")
    return "\n".join(lines)


def ablation_cells(victim: str, seeds: int, iterations: int) -> list[Cell]:
    return [Cell("straight", victim, "targeted", (("epsilon", e), ("window", t)), tuple(range(seeds)), None,
                 iterations) for (e, t) in THESIS_TABLE_5_3]


def ablation_table(results: dict) -> str:
    lines = ["Table 5.3 — straight: attack loss (final-frame ‖s_T − s_target‖² / pixels) and action error; thesis in ()",
             f"{'ε':>5s} " + " ".join(f"{'T=' + str(t):>30s}" for t in (15, 25, 30))]
    for e in (0.1, 0.3, 0.5, 0.9):
        row = []
        for t in (15, 25, 30):
            res = next((r for c, r in results.items() if dict(c.params) == {"epsilon": e, "window": t}), None)
            lt, at = THESIS_TABLE_5_3[(e, t)]
            if res is None:
                row.append(f"{'failed':>30s}")
                continue
            loss = res.metrics["image_distance"]["mean"] / (96 * 96)
            ae = res.metrics["action_error"]["mean"]
            row.append(f"{loss:6.3f} ({lt:.3f}) {ae:6.3f} ({at:.3f})")
        lines.append(f"{e:5.1f} " + " ".join(f"{x:>30s}" for x in row))
    return "\n".join(lines)
