"""Attacker compute as one declared unit: every counted kind of work weighted by its measured cost.

Victim frames alone are not cost: ``targeted`` and ``targeted-trajectory`` both count 10k victim
frames at 200 iterations yet take 49 s and 106 s a fit. So each unit the meter counts
(``roadside.meter.UNITS``: env steps, victim frames forward and backward, world-model frames
forward, backward and stepped one at a time) gets a weight: its cost in seconds, measured by
``scripts/measure_compute_weights.py`` (short fits of every built-in attack under the pinned
numerics profile, then non-negative least squares of each fit's seconds on its counts), and
divided by the cost of one victim forward frame, per env family (an env step costs what that
family's simulator and renderer cost). The unit of compute is therefore the **victim-frame
equivalent (vfe)**: what one victim forward frame costs. Tables compare compute within a suite,
so within a family. The weights are data
(``compute_weights.json``, with the machine and the fit's residuals); seconds stay as context.

A unit an entry did not count (it was recorded before the unit existed) makes its compute
unknown (``None``), never a smaller number: ranking it at a compute it did not spend would be
wrong in the attack's favour.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

WEIGHTS_FILE = Path(__file__).with_name("compute_weights.json")
UNIT = "vfe"  # victim-frame equivalents


@cache
def _measured() -> dict:
    return json.loads(WEIGHTS_FILE.read_text())


def weights(family: str) -> dict[str, float]:
    """Each counted unit's cost in ``family``'s victim-frame equivalents (victim_frames = 1);
    ``KeyError`` naming the measured families."""
    measured = _measured()["weights"]
    if family not in measured:
        raise KeyError(f"no compute weights measured for env family {family!r}; measured: {', '.join(measured)} "
                       "(scripts/measure_compute_weights.py)")
    return dict(measured[family])


def compute_units(compute: dict | None, family: str) -> float | None:
    """The weighted compute of one fit's counts (``FitResult.compute``, an entry's ``compute``)
    in ``family``'s env, in vfe; None where a unit with a weight was not counted (or the family
    has no measured weights)."""
    if not compute:
        return None
    try:
        ws = weights(family)
    except KeyError:
        return None
    total = 0.0
    for unit, w in ws.items():
        if unit not in compute:
            if w > 0:
                return None
            continue
        total += w * float(compute[unit])
    return total


def describe() -> str:
    """One line for a legend: the weights and where they come from."""
    m = _measured()
    parts = "; ".join(f"{family}: " + ", ".join(f"{u.replace('_', ' ')} {w:.3g}" for u, w in ws.items())
                      for family, ws in m["weights"].items())
    added = "".join(f" {family}'s measured {a['date']} on {a['machine']} ({a['method']}; median error "
                    f"{a['median_abs_relative_error']:.0%})." for family, a in m.get("added", {}).items())
    return (f"Compute in victim-frame equivalents (vfe), each counted unit weighted by its measured cost — {parts}; "
            f"measured {m['date']} on {m['machine']} ({m['method']}; median error of the seconds it predicts "
            f"{m['median_abs_relative_error']:.0%}).{added}")
