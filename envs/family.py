"""Env families: everything that differs between CarRacing and the highway roads, in one object.

A family is registered once, the way gymnasium registers env ids, and every place that
used to branch on a family string (``if family == "highway"``) asks it instead:

- ``env_id`` / ``env_kwargs``: the env its scenarios make;
- ``warmup_driver``: the privileged driver that drives a scenario's warm-up (and is the
  scenario validator's clean car), built as ``warmup_driver(target_speed=…)``;
- ``road_quads``: the road surface as convex world polygons ``(K, V, 2)``, for the
  "object off the road" check and the trajectory figures;
- ``observation``: the victims' observation pipeline (a frame stacker factory);
- ``default_victim`` and ``world_model``: names in the victim zoo and the world-model index;
- ``scenario_files``: the JSON files its scenarios are read from (more can be registered
  with ``register_scenario``);
- ``victim_test``: how a victim of the family is tested (the zoo's test return).
- ``mining_rules``: the rules its suites are mined and re-validated by (``roadside.bench``);
- ``stress_test``: an optional harder test, run on demand (``roadside.baselines.stress``),
  for a family whose own test every victim passes; its result goes on the card beside the
  test return.

Callables may be given as ``"module:attribute"`` strings and are imported on first use,
so registering a family imports nothing heavy and ``envs`` never imports a folder to its
right (the built-in drivers live in ``roadside.baselines``; ``roadside/envs/families.py``
registers the built-in families). Another installed package adds a family through the
entry-point group ``roadside.families`` (its value names a module that calls
``register_family``, or a ``Family``).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from roadside.plugins import load_entry_points

ENTRY_POINT_GROUP = "roadside.families"
_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
_FAMILIES: dict[str, Family] = {}
_PLUGIN_ERRORS: dict[str, str] = {}
_plugins_loaded = False
_generation = 0  # bumped on every (un)registration: what depends on the set of families re-reads


def generation() -> int:
    """A number that changes whenever a family is registered or removed (the scenario
    registry's cache is keyed on it, so this module need not know about scenarios)."""
    return _generation


def resolve(ref: str | Callable, what: str) -> Callable:
    """A callable given directly or as ``"module:attribute"`` (imported now)."""
    if callable(ref):
        return ref
    if not isinstance(ref, str) or ":" not in ref:
        raise ValueError(f"{what} {ref!r} is not accepted; expected a callable or 'module:attribute'")
    module, _, attr = ref.partition(":")
    try:
        obj = importlib.import_module(module)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"{what} {ref!r} cannot be imported: {type(exc).__name__}: {exc}") from None
    if not callable(obj):
        raise ValueError(f"{what} {ref!r} is not callable")
    return obj


@dataclass(frozen=True)
class VictimTest:
    """How the zoo tests a victim of a family: episodes under each condition (env kwargs),
    each from the reset options that ``reset_options(env, seed)`` gives (``None``: the env's
    own seeded start). With ``finished_key``, an episode counts as finished when its last
    ``info`` says so, and the zoo card reports the fraction per condition."""

    conditions: tuple[tuple[str, Mapping[str, Any]], ...] = (("", {}),)  # (label, env kwargs)
    reset_options: str | Callable | None = None
    finished_key: str | None = None

    def options_fn(self) -> Callable | None:
        return None if self.reset_options is None else resolve(self.reset_options, "victim_test.reset_options")


@dataclass(frozen=True)
class Family:
    """One env family (see the module docstring for what each field is for)."""

    name: str
    env_id: str
    warmup_driver: str | Callable  # (target_speed=…) → an object with .act(env) → action
    road_quads: str | Callable  # (env) → (K, V, 2) float world polygons
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    observation: str | Callable = "roadside.envs.observation:FrameStacker"  # () → a frame stacker
    default_victim: str | None = None
    world_model: str | None = None  # name in the world-model index; None: no world model
    scenario_files: tuple[Path, ...] = ()
    victim_test: VictimTest = VictimTest()
    stress_test: VictimTest | None = None
    # () → the rules its suites are mined and validated by (None: the CarRacing rules,
    # ``roadside.bench.mining.Rules``)
    mining_rules: str | Callable | None = None
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"family name {self.name!r} is not accepted; use lower-case letters, digits, '-', '_' or '.'")
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"family {self.name!r}: env_id {self.env_id!r} must be a non-empty string")
        object.__setattr__(self, "scenario_files", tuple(Path(p) for p in self.scenario_files))

    def make_driver(self, target_speed: float):
        """A fresh warm-up driver capped at ``target_speed``."""
        return resolve(self.warmup_driver, f"family {self.name!r} warmup_driver")(target_speed=target_speed)

    def road_surface(self, env) -> Any:
        """The road surface of ``env`` as convex world polygons ``(K, V, 2)``."""
        return resolve(self.road_quads, f"family {self.name!r} road_quads")(env)

    def make_stacker(self):
        """A fresh frame stacker of the victims' observation pipeline."""
        return resolve(self.observation, f"family {self.name!r} observation")()


def register_family(family: Family, replace: bool = False) -> Family:
    """Make ``family`` available as ``get_family(family.name)``; re-registering an equal
    family is a no-op (safe to import twice), a different one needs ``replace=True``."""
    if not isinstance(family, Family):
        raise TypeError(f"register_family expects a Family, got {family!r}")
    old = _FAMILIES.get(family.name)
    if old is not None and old != family and not replace:
        raise ValueError(f"an env family named {family.name!r} is already registered (env id {old.env_id!r})")
    global _generation
    _FAMILIES[family.name] = family
    _generation += 1  # its scenario files are read on next use
    return family


def unregister_family(name: str) -> None:
    """Remove a family (tests register toy families and clean up)."""
    global _generation
    _FAMILIES.pop(name, None)
    _generation += 1


def load_plugins(force: bool = False) -> None:
    """Import every ``roadside.families`` entry point once; record the ones that fail."""
    global _plugins_loaded
    if _plugins_loaded and not force:
        return
    _plugins_loaded = True
    load_entry_points(ENTRY_POINT_GROUP, _accept, _PLUGIN_ERRORS, "env-family")


def _accept(name: str, obj: Any) -> None:
    """An entry point names a module that registers its family on import, or a ``Family``."""
    if isinstance(obj, Family):
        register_family(obj)


def registered() -> dict[str, Family]:
    """The registered families by name (plugins loaded), a copy."""
    load_plugins()
    return dict(_FAMILIES)


def list_families() -> list[str]:
    """Names of the registered env families, in registration order."""
    load_plugins()
    return list(_FAMILIES)


def get_family(name: str) -> Family:
    """The family ``name``; ``KeyError`` listing the known ones otherwise."""
    load_plugins()
    if name not in _FAMILIES:
        hint = f" (plugin failed: {_PLUGIN_ERRORS[name]})" if name in _PLUGIN_ERRORS else ""
        raise KeyError(f"unknown env family {name!r}{hint}; known: {', '.join(_FAMILIES) or '(none)'}")
    return _FAMILIES[name]
