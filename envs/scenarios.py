"""The scenario registry: which scenarios exist, read from the families' files and registered.

A scenario is data (:mod:`roadside.envs.scenario`): a track, a start, an attack window, an
object placement Φ and a target.

The CarRacing scenarios of the thesis (§5.1: the clean car goes straight, turns left, turns
right) live in ``scenarios.json`` beside this file, written by
``scripts/make_scenarios.py`` (which documents how each number was chosen); the
HighwayRoad scenarios (``highway-straight``, ``highway-left``, ``highway-right``, the right
road the mirror image of the left) are written into the same file by
``scripts/make_highway_scenarios.py``. A scenario is reproduced from its data alone: reset
the track seed with the car at rest at ``start_pose``, let its family's warm-up driver
(capped at ``warmup_speed``) drive ``warmup_steps`` steps, and the attack window begins.

Everything that differs between families (the warm-up driver, the road surface) comes from
the scenario's registered :class:`~roadside.envs.family.Family`. Scenarios are read from
the families' ``scenario_files`` and from every file named in ``$ROADSIDE_SCENARIOS``
(``os.pathsep``-separated: what ``roadside scenarios|bench --scenario-file`` set, so that the
grid's worker processes see them too); more are added in-process with ``register_scenario``
or ``load_scenario_file(path)``.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from roadside.envs.family import generation, get_family, registered
from roadside.envs.scenario import (STACK, VIEW_COLS, VIEW_ROWS, Scenario, View,  # noqa: F401  (importable
                                    observe, read_scenario_file, scenario_from_dict)  # from the registry too)
from roadside.envs.suites import list_suites, suite_files, suite_scenarios

SCENARIOS_VARIABLE = "ROADSIDE_SCENARIOS"
_REGISTERED: dict[str, Scenario] = {}  # by register_scenario / load_scenario_file


def register_scenario(scenario: Scenario, replace: bool = False) -> Scenario:
    """Make ``scenario`` available as ``get_scenario(scenario.name)``. Its family must be
    registered; a different scenario of the same name needs ``replace=True``."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"register_scenario expects a Scenario, got {scenario!r}")
    get_family(scenario.family)  # KeyError listing the known families
    old = _registry().get(scenario.name)
    if old is not None and old != scenario and not replace:
        raise ValueError(f"a scenario named {scenario.name!r} is already registered (family {old.family!r})")
    _REGISTERED[scenario.name] = scenario
    forget_files()
    return scenario


def load_scenario_file(path: str | Path, replace: bool = False) -> list[str]:
    """Register every scenario of a JSON file; returns their names."""
    return [register_scenario(s, replace=replace).name for s in read_scenario_file(path)]


def unregister_scenario(name: str) -> None:
    _REGISTERED.pop(name, None)
    forget_files()


def forget_files() -> None:
    """Drop the cached registry (a scenario was (un)registered, or a scenario file changed);
    a family's (un)registration is seen through ``family.generation``."""
    _read.cache_clear()


def _registry() -> dict[str, Scenario]:
    families = registered()  # loads the family plugins first
    return _read(generation(), tuple(families))


@lru_cache(maxsize=1)
def _read(_generation: int, families: tuple[str, ...]) -> dict[str, Scenario]:
    """Every scenario of the registered ``families`` (names), read once per set of families."""
    out: dict[str, Scenario] = {}
    files = dict.fromkeys([*(p for name in families for p in get_family(name).scenario_files),
                           *(Path(p) for p in os.environ.get(SCENARIOS_VARIABLE, "").split(os.pathsep) if p)])
    for path in files:
        for s in read_scenario_file(path):
            if s.family in families:
                out[s.name] = s
    for path in suite_files():  # mined instances: listed only by suite (``list_scenarios``)
        for s in suite_scenarios(path):
            if s.family in families:
                out[s.name] = s
    out.update({n: s for n, s in _REGISTERED.items() if s.family in families})
    return out


def list_scenarios(family: str | None = None, suite: str | None = None) -> list[str]:
    """Names of the registered scenarios (of one family, if given). Instances of mined suites
    are listed only when their ``suite`` is asked for (``roadside.envs.suites``), so that a
    default selection stays the hand-placed scenarios."""
    if family is not None:
        get_family(family)
    wanted = suite or ""
    return [n for n, s in _registry().items() if (family is None or s.family == family) and s.suite == wanted]


def get_scenario(name: str) -> Scenario:
    try:
        return _registry()[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r}; known: {', '.join(list_scenarios())} "
                       f"(and the instances of the suites {', '.join(list_suites())})") from None
