"""A behaviour fingerprint: one sha256 per piece of work, so that a refactor can show it changed nothing.

    python scripts/fingerprint.py > before.txt   # on the old code
    python scripts/fingerprint.py > after.txt    # on the new
    diff before.txt after.txt                    # empty: the same numbers

It runs, on the pinned numerics profile and in fresh temporary folders (nothing in the
checkout is written): a few small benchmark cells of both families (targeted, untargeted and
random; per-start metrics, textures, losses, trajectories), one test episode of every zoo
victim, a world-model data collection, the leaderboard tables rebuilt from the shipped
entries, and the listing commands' output. Timings, dates, commits and the machine are left
out of the hashes (they differ run to run by design). About two minutes on two cores.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import roadside  # noqa: F401  (first: the pinned numerics profile)

ROOT = Path(__file__).resolve().parents[1]
VOLATILE = ("seconds", "git_commit", "machine", "key", "date", "computed_on", "package_version")


def _stable(value):
    """``value`` without the fields that differ run to run (timings, commit, machine)."""
    if isinstance(value, dict):
        return {k: _stable(v) for k, v in value.items() if not any(w in k for w in VOLATILE)}
    if isinstance(value, (list, tuple)):
        return [_stable(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def digest(value) -> str:
    if isinstance(value, bytes):
        data = value
    else:
        data = json.dumps(_stable(value), sort_keys=True, default=repr).encode()
    return hashlib.sha256(data).hexdigest()[:16]


def cells() -> dict[str, str]:
    from roadside.bench.grid import Cell, run_grid

    grid = [
        Cell("left", "carracing-ppo-bc", "targeted", params=(("iterations", 3),), eval_seeds=(0, 1), fit_seeds=1),
        Cell("left", "carracing-ppo-bc", "untargeted", params=(("iterations", 3),), eval_seeds=(0,), fit_seeds=1),
        Cell("right", "carracing-ppo-bc", "random", eval_seeds=(0,), fit_seeds=2),
        Cell("highway-left", "highway-ppo-bc", "targeted", params=(("iterations", 3),), eval_seeds=(0,), fit_seeds=1),
    ]
    with tempfile.TemporaryDirectory() as cache:
        outcome = run_grid(grid, workers=1, cache_dir=Path(cache), progress=False)
    if outcome.failures:
        raise SystemExit(f"cells failed: {outcome.failures}")
    out = {}
    for cell in grid:
        result = outcome.results[cell]
        out[f"cell {cell.attack}/{cell.scenario}"] = digest(result.to_dict())
    return out


def zoo() -> dict[str, str]:
    from roadside.baselines import list_victims
    from roadside.baselines.evaluation import evaluate_victim, first_test_seeds
    from roadside.baselines.zoo import get_entry
    from roadside.envs.family import get_family

    out = {}
    for name in list_victims():
        family = get_family(get_entry(name).family)
        infos: list = []
        values: list = []  # the critic's value and the reward at every step
        returns = evaluate_victim(name, seeds=first_test_seeds(1), progress=False, n_envs=1,
                                  env_id=family.env_id, max_steps=300, final_infos=infos, values=values)
        out[f"victim {name} test episode"] = digest({"returns": returns, "info": [repr(i) for i in infos],
                                                     "values": values})
    return out


def world_model_data() -> dict[str, str]:
    from roadside.attacks.worldmodel.collect import collect
    from roadside.baselines import load_victim
    from roadside.envs.scenarios import get_scenario

    policy = load_victim("carracing-ppo-bc")
    data = collect([get_scenario("left"), get_scenario("straight")], policy, rollouts=3, length=20, seed=0,
                   progress=False, batch=2)
    return {"world-model collection": digest({k: getattr(data, k) for k in vars(data)})}


def tables() -> dict[str, str]:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        board = Path(tmp) / "leaderboard"
        shutil.copytree(ROOT / "leaderboard", board, ignore=shutil.ignore_patterns("*.py", "__pycache__"))
        env = {**os.environ, "ROADSIDE_LEADERBOARD": str(board)}
        subprocess.run([sys.executable, "-m", "roadside", "leaderboard", "build"], env=env, check=True,
                       capture_output=True)
        for name in ("LEADERBOARD.md", "SUITES.md", "VICTIMS.md", "leaderboard.csv", "suites.csv",
                     "victims.csv", "transfer.csv", "index.html"):
            out[f"table {name}"] = digest((board / name).read_bytes())
        for command in (["leaderboard", "show"], ["attacks"], ["scenarios"], ["scenarios", "--suites"], ["victims"]):
            done = subprocess.run([sys.executable, "-m", "roadside", *command], env=env, check=True,
                                  capture_output=True)
            out[f"command roadside {' '.join(command)}"] = digest(done.stdout)
    return out


def main() -> int:
    for part in (tables, world_model_data, zoo, cells):
        for name, value in part().items():
            print(f"{value}  {name}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
