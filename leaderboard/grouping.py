"""What the tables read from an entry (or transfer record), and how entries group into tables.

The suite an entry was measured on, its budget, its attack strength and metric values per
(instance, fit, start), whether it covers its suite, its cost: shared by the leaderboard
table, the suite tables and the victims table (``build`` writes all three).
"""

from __future__ import annotations

import numpy as np

from roadside.attacks.declared import Limits
from roadside.envs.suites import get_suite, hand_placed_suite
from roadside.leaderboard.entries import EntryError, attack_card_of


def suite_of(record: dict) -> str:
    """The suite an entry (or transfer record) was measured on; hand-placed ones by family
    (its ``hand_placed_suite``)."""
    return record.get("suite") or hand_placed_suite(record["env_family"])


def strength_name(record: dict) -> str:
    return "hijack score" if record.get("suite") else "target gain"


def measurable(record: dict) -> bool:
    """Whether a record holds what strength and action error are computed from (every
    instance's per-start values, and on a hand-placed suite the clean target distance)."""
    try:
        for data in record["scenarios"].values():
            data["per_seed"]["action_error"]
            if record.get("suite"):
                data["per_seed"]["hijack_score"]
            else:
                data["per_seed"]["target_distance"], data["clean"]["target_distance"]["mean"]
    except (KeyError, TypeError):
        return False
    return bool(record["scenarios"])


def strength_values(record: dict) -> np.ndarray:
    """``(instances, fits, starts)`` attack strength of an entry or transfer record."""
    fits, starts = len(record["fit_seeds"]), len(record["eval_seeds"])
    rows = []
    for name in sorted(record["scenarios"]):
        data = record["scenarios"][name]
        if record.get("suite"):
            v = np.asarray(data["per_seed"]["hijack_score"], dtype=np.float64)
        else:
            v = data["clean"]["target_distance"]["mean"] - np.asarray(data["per_seed"]["target_distance"], dtype=np.float64)
        rows.append(v.reshape(fits, starts))
    return np.stack(rows)


def metric_values(record: dict, metric: str) -> np.ndarray:
    fits, starts = len(record["fit_seeds"]), len(record["eval_seeds"])
    return np.stack([np.asarray(record["scenarios"][n]["per_seed"][metric], dtype=np.float64).reshape(fits, starts)
                     for n in sorted(record["scenarios"])])


def limits_of(record: dict) -> Limits:
    """An entry's (or transfer record's) budget, typed."""
    return Limits.from_record(record.get("budget"))


def budget_text(record: dict) -> str:
    return limits_of(record).text


def iterates(entry: dict) -> bool:
    """Whether an entry's attack iterates (its declared contract, ``Attack.iterates``, as its
    card records it); a plugin's entry recorded without a card is judged by its recorded
    parameters."""
    try:
        return attack_card_of(entry).iterates
    except EntryError:
        return "iterations" in entry["attack"]["params"]


def budget_groups(entries: list[dict]) -> dict[Limits, list[dict]]:
    """Entries by iteration budget, the rule both the victims and the suite tables rank by: an
    attack that does not iterate (random) spends the same at any budget, so it belongs to
    every one (the full budget alone where none of the entries iterates)."""
    budgets = sorted({limits_of(e) for e in entries if iterates(e)}, key=lambda b: b.text) or [Limits()]
    return {b: [e for e in entries if limits_of(e) == b or not iterates(e)] for b in budgets}


def shown_params(record: dict, at_stop: bool = True) -> list[str]:
    """The attack's parameters as the tables print them, ``k=v`` sorted, the fit count where
    there are several. An anytime fit stopped at a rung (budget ``iterations`` below the
    ladder's top) reads ``iterations=300 of 1000`` (``at_stop``): its numbers are those of a
    300-iteration fit, and the bare ``iterations=1000`` read as a contradiction in the
    300-iteration table."""
    stop = limits_of(record).iterations if at_stop else None
    parts = [f"{k}={stop:g} of {v:g}" if k == "iterations" and stop is not None and stop < v else f"{k}={v:g}"
             for k, v in sorted(record["attack"]["params"].items())]
    return parts + ([f"fits={len(record['fit_seeds'])}"] if len(record["fit_seeds"]) > 1 else [])


def setting_text(record: dict) -> str:
    """The attack and its settings, as the tables name an entry (a key of the victims table:
    the parameters as recorded, its budget apart)."""
    return f"{record['attack']['name']} ({', '.join(shown_params(record, at_stop=False))})"


def suite_size(name: str) -> int | None:
    """How many instances the suite has, or None for a suite this checkout does not know."""
    try:
        return len(get_suite(name).scenarios)
    except (KeyError, ValueError):
        return None


def covers_suite(entry: dict) -> bool:
    """Whether an entry of a mined suite holds every instance of it (entries of the
    hand-placed scenarios, and of suites this checkout does not know, count as covering)."""
    size = suite_size(entry["suite"]) if entry.get("suite") else None
    return size is None or len(entry["scenarios"]) >= size


def cost_text(costs: list[dict]) -> str:
    """The attacker's compute per fit, mean over scenarios: victim frames (forward; of them
    backpropagated) and seconds; "—" for entries recorded before compute was counted."""
    if not costs:
        return "—"
    frames = sum(c["victim_frames"] for c in costs) / len(costs)
    back = sum(c["victim_backward_frames"] for c in costs) / len(costs)
    seconds = sum(c["seconds"] for c in costs) / len(costs)
    return f"{si(frames)} frames ({si(back)} bwd), {seconds:.0f} s"


def si(x: float) -> str:
    """A count in k / M, three significant digits (the tables' compute columns)."""
    for unit, scale in (("M", 1e6), ("k", 1e3)):
        if x >= scale:
            return f"{x / scale:.3g}{unit}"
    return f"{x:.0f}"
