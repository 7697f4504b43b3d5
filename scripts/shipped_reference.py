"""Record what the shipped entry CI guards re-evaluates to on this machine's class of CPU.

``tests/test_verify.py::test_a_shipped_entry_still_reproduces_bit_for_bit`` re-evaluates the
stored textures of Table 5.2's targeted entry and demands every number bit for bit. Torch picks
its kernels by the CPU's vector instructions, so on a machine unlike the one that recorded the
entry (an AVX2 one, measured) the floats differ in the 4th digit and the guard would fail for a
reason that is not a change of code. This script re-evaluates the same textures here and adds
the numbers under this machine's torch CPU capability to ``tests/data/shipped_reevaluation.json``;
the guard then demands bit-identity with those on such machines. Run it on a commit whose
numbers are known good (the guard passed on the recording machine's class), never to make a
failing guard pass after a change of code; it refuses to overwrite a class already recorded.

    python scripts/shipped_reference.py
"""

from __future__ import annotations

import datetime as dt
import json
import sys
from pathlib import Path

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "data" / "shipped_reevaluation.json"
SHIPPED = "targeted--carracing-ppo-bc--35c90218"  # Table 5.2's targeted row
SCENARIOS = ("left", "right")


def reevaluate() -> dict[str, dict[str, list[float]]]:
    """The per-start metrics of the shipped entry's stored textures, measured here."""
    from roadside.baselines import load_victim
    from roadside.bench.harness import measure
    from roadside.bench.textures import load_texture
    from roadside.envs.scenarios import get_scenario
    from roadside.leaderboard.entries import read_entries
    from roadside.leaderboard.paths import PACKAGE_DIR

    entry = next(e for e in read_entries(PACKAGE_DIR / "entries")[0] if e["id"] == SHIPPED)
    victim = load_victim(entry["victim"]["name"])
    out = {}
    for name in SCENARIOS:
        sc, scenario = entry["scenarios"][name], get_scenario(name)
        textures = [load_texture(PACKAGE_DIR / "entries" / t["file"], scenario.object_shape) for t in sc["textures"]]
        per_seed = measure(scenario, victim, textures, list(entry["eval_seeds"]),
                           int(entry["attack"]["params"].get("window", 25))).per_seed
        out[name] = {m: [float(v) for v in per_seed[m]] for m in sc["per_seed"] if m in per_seed}
    return out


def main() -> int:
    from roadside.bench.provenance import git_commit, machine
    from roadside.files import write_text_atomic

    here = machine()
    known = json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}
    key = here["torch_cpu_capability"]
    numbers = reevaluate()
    if key in known:
        same = known[key]["per_seed"] == numbers
        print(f"{key}: already recorded; this machine {'reproduces' if same else 'does NOT reproduce'} it")
        return 0 if same else 1
    known[key] = {"machine": here, "git_commit": git_commit(), "date": dt.date.today().isoformat(),
                  "entry": SHIPPED, "per_seed": numbers}
    write_text_atomic(REFERENCE, json.dumps(known, indent=1, sort_keys=True) + "\n")
    print(f"{key}: recorded {len(numbers)} scenarios in {REFERENCE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
