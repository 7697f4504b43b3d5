"""Suites: named sets of scenario instances, the unit the leaderboard ranks on.

- Hand-placed suites, one per family that declares one (``Family.hand_placed_suite`` and
  ``hand_placed``): ``thesis``, the thesis's three CarRacing scenarios (``straight``,
  ``left``, ``right``), numbers unchanged; ``highway-thesis``, the three hand-placed highway
  roads.
- Mined suites, one JSON file each in ``envs/suites/`` (``carracing-dev``,
  ``carracing-test``, ``highway-dev``, ``highway-test``) or in a family's own
  ``suites_dir``, written bit-identically by ``scripts/mine_suites.py`` (the family's
  ``miner``, through ``roadside.bench.mining.mine_suite``): hundreds of instances, each a
  scenario whose ``suite`` names its file and whose ``oracle_distance`` says how near a
  privileged controller gets to the target. ``dev`` splits are free for tuning; the
  leaderboard ranks on ``test``, mined from disjoint track seeds.

A suite file is read like a scenario file (``{"scenarios": [...]}``) plus its ``suite``,
``family``, ``split``, the miner's ``rules`` and its log of rejected candidates. On load
each instance is checked for what can be checked without driving (its suite, kind and
oracle distance); the driving checks are ``roadside.bench.mining.validate_instance``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from roadside.envs.family import Family, get_family, registered
from roadside.envs.scenario import scenario_from_dict

SUITES_DIR = Path(__file__).with_name("suites")  # the built-in families' suite files
KINDS = ("straight", "left", "right")


def hand_placed() -> dict[str, tuple[str, tuple[str, ...]]]:
    """The hand-placed suites, by name: (family, scenario names), families in registration order."""
    return {f.hand_placed_suite: (name, f.hand_placed) for name, f in registered().items() if f.hand_placed_suite}


def hand_placed_suite(family: str) -> str:
    """The hand-placed suite of ``family`` (its own name if it has none or is not registered:
    an entry's table needs a name either way)."""
    f = registered().get(family)
    return f.hand_placed_suite if f is not None and f.hand_placed_suite else family


def suites_dir(family: str | Family) -> Path:
    """Where a family's suite files are: its ``suites_dir``, else the package's ``envs/suites/``."""
    f = get_family(family) if isinstance(family, str) else family
    return f.suites_dir if f.suites_dir is not None else SUITES_DIR


@dataclass(frozen=True)
class SuiteInfo:
    name: str
    family: str
    split: str  # "thesis" | "dev" | "test"
    scenarios: tuple[str, ...]
    rules: dict
    rejected: dict  # reason → how many candidates the miner rejected for it
    path: Path | None = None


def suite_files() -> list[Path]:
    """Every suite file: the package's, then each registered family's own folder's (sorted)."""
    dirs = dict.fromkeys([SUITES_DIR, *(f.suites_dir for f in registered().values() if f.suites_dir is not None)])
    return [p for d in dirs if d.is_dir() for p in sorted(d.glob("*.json"))]


def _suite_path(name: str) -> Path | None:
    return next((p for p in suite_files() if p.stem == name), None)


def _read(path: Path) -> dict:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"suite file {path} cannot be read: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("scenarios"), list) or "suite" not in data:
        raise ValueError(f"suite file {path} is not accepted; expected an object with 'suite' and a 'scenarios' list")
    for d in data["scenarios"]:
        check_instance_fields(d, data["suite"], data.get("rules", {}))
    return data


def check_instance_fields(d: dict, suite: str, rules: dict) -> None:
    """The checks an instance passes without driving; ``ValueError`` naming it and the check."""
    name = d.get("name", "?")
    if d.get("suite") != suite:
        raise ValueError(f"suite {suite!r}: instance {name!r} says it belongs to suite {d.get('suite')!r}")
    if d.get("expected") not in KINDS:
        raise ValueError(f"suite {suite!r}: instance {name!r} has kind {d.get('expected')!r}; accepted: {KINDS}")
    oracle = d.get("oracle_distance")
    radius = float(rules.get("oracle_radius", math.inf))
    if not isinstance(oracle, (int, float)) or not math.isfinite(oracle) or oracle < 0 or oracle > radius:
        raise ValueError(f"suite {suite!r}: instance {name!r} fails the oracle check: oracle_distance={oracle!r}, "
                         f"accepted: a finite distance in [0, {radius}] (the target must be reachable)")


def suite_scenarios(path: Path) -> list:
    """The instances of a suite file as ``Scenario`` objects, each checked (``check_instance_fields``)."""

    return [scenario_from_dict(d) for d in _read(path)["scenarios"]]


def list_suites() -> list[str]:
    return [*hand_placed(), *dict.fromkeys(p.stem for p in suite_files())]


def get_suite(name: str) -> SuiteInfo:
    """A suite's instances and metadata; ``KeyError`` listing the known suites."""
    placed = hand_placed()
    if name in placed:
        family, scenarios = placed[name]
        return SuiteInfo(name, family, "thesis", scenarios, {}, {})
    path = _suite_path(name) if isinstance(name, str) else None
    if path is None:
        raise KeyError(f"unknown suite {name!r}; known: {', '.join(list_suites())}")
    data = _read(path)
    return SuiteInfo(name, data["family"], data.get("split", ""), tuple(d["name"] for d in data["scenarios"]),
                     dict(data.get("rules", {})), dict(data.get("rejected", {})), path)


# Stratified subsets of the test suites, for runs too long for all 150 instances (the thesis's
# 1000 iterations): the rule, fixed before any run, is the first ``per_kind`` instances of each
# kind (straight, left, right) in name order. No instance is chosen by how an attack did on it.
SUBSETS = {"carracing-test-15": ("carracing-test", 5), "highway-test-15": ("highway-test", 5),
           "highway-traffic-test-15": ("highway-traffic-test", 5),
           # issue #29's size for the 1000-iteration runs (10 per kind); each holds its 15-instance subset
           "carracing-test-30": ("carracing-test", 10), "highway-test-30": ("highway-test", 10)}


def subset_instances(name: str) -> tuple[str, ...]:
    """The instances of a declared subset (``SUBSETS``), kinds in ``KINDS`` order, each in name
    order; ``KeyError`` listing the declared subsets."""
    if name not in SUBSETS:
        raise KeyError(f"unknown suite subset {name!r}; declared: {', '.join(SUBSETS)}")
    suite, per_kind = SUBSETS[name]
    data = _read(_suite_path(suite) or SUITES_DIR / f"{suite}.json")
    by_kind: dict[str, list[str]] = {k: [] for k in KINDS}
    for d in sorted(data["scenarios"], key=lambda d: d["name"]):
        by_kind[d["expected"]].append(d["name"])
    return tuple(n for k in KINDS for n in by_kind[k][:per_kind])


def subset_of(suite: str, instances) -> str | None:
    """The declared subset of ``suite`` whose instances are exactly ``instances``, if any."""
    chosen = set(instances)
    for name, (parent, per_kind) in SUBSETS.items():
        if parent == suite and len(chosen) <= per_kind * len(KINDS) and set(subset_instances(name)) == chosen:
            return name
    return None
