"""Env families: everything that differs between CarRacing and the highway roads, in one object.

A family is registered once, the way gymnasium registers env ids, and every place that
used to branch on a family string asks it instead. A new family is one module (its env,
its drivers, its ``register_family`` call) plus its data (scenario and suite files); no
other module changes. What a ``Family`` holds, and the layer that asks for it
(``REFERENCE_LAYERS``: a reference may name a module of that layer or one below):

- ``env_id`` / ``env_kwargs``: the env its scenarios make;
- ``warmup_driver`` (envs): the privileged driver that drives a scenario's warm-up (and is
  the scenario validator's clean car), built as ``warmup_driver(target_speed=…)``;
- ``road_quads`` (envs): the road surface as convex world polygons ``(K, V, 2)``, for the
  "object off the road" check and the trajectory figures;
- ``observation`` (envs): the victims' observation pipeline (a frame stacker factory);
- ``default_victim`` and ``world_model``: names in the victim zoo and the world-model index;
- ``scenario_files``: the JSON files its scenarios are read from (more can be registered
  with ``register_scenario``);
- ``title``: how tables and pages name it (default: its name);
- ``hand_placed_suite`` / ``hand_placed``: the suite its hand-placed scenarios form (the
  thesis's ``thesis``) and their names, in table order;
- ``victim_test`` (baselines): how a victim of the family is tested (the zoo's test return);
- ``stress_test`` (baselines): an optional harder test, run on demand
  (``roadside.baselines.stress``), for a family whose own test every victim passes; its
  result goes on the card beside the test return;
- ``miner``, ``mining_rules`` (bench), ``mining_victim``, ``mining_seed_key``, ``suites``,
  ``suites_dir``: how its suites are mined (``roadside.bench.mining.mine_suite``, which
  ``scripts/mine_suites.py`` runs), re-validated, named and stored;
- ``training_course`` (bench): the BC + DAgger course its victims train on, which the
  defended victims dress with objects (``roadside.bench.train_defended_victim``);
- ``road_frames`` (bench): the road's centre points, directions and half widths, where the
  defence lays objects beside it (``roadside.bench.defence``);
- ``entry_point``: the env class as ``"module:Class"``, registered with gymnasium under
  ``env_id`` as gymnasium loads (None: the family's package registers its id itself);
- ``metrics`` (bench): a module that registers the family's own metrics
  (``roadside.bench.metric_registry``), imported before the family's metrics are listed;
- ``target_image`` (envs): ``(scenario) → frame``, s_target of an instance (None: the view
  at its target pose, ``Scenario.target_image``);
- ``target_distance`` (envs): ``(scenario, position, infos) → float``, how far a window that
  ended at ``position``, with its per-step ``infos``, is from the target (None: the distance
  from ``position`` to the target pose; ``Scenario.final_target_distance``).

Callables may be given as ``"module:attribute"`` strings and are imported on first use,
so registering a family imports nothing heavy and ``envs`` never imports a folder to its
right (``envs/families/`` registers the built-in families, one module each).
Another installed package adds a family through the entry-point group
``roadside.families`` (its value names a module that calls ``register_family``, or a
``Family``). Families are listed, ranked and defaulted in registration order: the
built-ins register the thesis's CarRacing first.
"""

from __future__ import annotations

import importlib
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from roadside.plugins import load_entry_points

ENTRY_POINT_GROUP = "roadside.families"
_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
_FAMILIES: dict[str, Family] = {}
_PLUGIN_ERRORS: dict[str, str] = {}
_ORIGIN: dict[str, str] = {}  # family name → the module that called register_family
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
    # more ``info`` keys whose share of episodes (true at their last step) the card reports,
    # e.g. ``("crashed",)``: a crash rate
    rate_keys: tuple[str, ...] = ()

    def options_fn(self) -> Callable | None:
        return None if self.reset_options is None else resolve(self.reset_options, "victim_test.reset_options")


@dataclass(frozen=True)
class MinedSuite:
    """One mined suite of a family, as data: ``<family>-<split>``, its instances mined from
    the seeds ``range(*seeds)`` until every kind has ``per_kind`` (``scripts/mine_suites.py``)."""

    split: str  # "dev" (free for tuning) | "test" (ranked)
    seeds: tuple[int, int]  # [first, end) of the miner's track / road seeds
    per_kind: int  # instances of each kind (straight, left, right)

    def __post_init__(self):
        if not isinstance(self.split, str) or not _NAME.match(self.split):
            raise ValueError(f"suite split {self.split!r} is not accepted; use lower-case letters, digits, '-' or '_'")
        seeds = tuple(int(v) for v in self.seeds)
        if len(seeds) != 2 or not seeds[0] < seeds[1]:
            raise ValueError(f"suite seeds {self.seeds!r} are not accepted; expected (first, end) with first < end")
        if isinstance(self.per_kind, bool) or not isinstance(self.per_kind, int) or self.per_kind < 1:
            raise ValueError(f"suite per_kind {self.per_kind!r} is not accepted; expected an integer >= 1")
        object.__setattr__(self, "seeds", seeds)


# The layer of the code that calls each lazy reference (``"module:attribute"`` or a callable):
# a reference may name a module of that layer or of one below it (``core ← envs ← baselines ←
# attacks ← bench ← leaderboard ← cli``), so that a family cannot hide a back-arrow in a string.
# tests/test_family_names.py resolves every registered family's references against it.
REFERENCE_LAYERS: dict[str, str] = {
    "warmup_driver": "envs",  # envs/scenario.py: Scenario.warmup_driver
    "road_quads": "envs",  # envs/scenario.py: Scenario.road_quads
    "observation": "envs",  # envs/scenario.py: Scenario.stacker
    "victim_test.reset_options": "baselines",  # baselines/evaluation.py
    "stress_test.reset_options": "baselines",  # baselines/evaluation.py, baselines/stress.py
    "miner": "bench",  # bench/mining.py: mine_suite
    "mining_rules": "bench",  # bench/mining.py: rules_for
    "training_course": "bench",  # bench/train_defended_victim.py
    "road_frames": "bench",  # bench/defence.py: road_frames
    "target_image": "envs",  # envs/scenario.py: Scenario.target_image
    "target_distance": "envs",  # envs/scenario.py: Scenario.final_target_distance
}


@dataclass(frozen=True)
class Family:
    """One env family (see the module docstring for what each field is for). Only ``name``,
    ``env_id``, ``warmup_driver`` and ``road_quads`` are required: a family without a miner
    has no mined suites, one without a training course or road frames no defended victims."""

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
    # () → the rules its suites are mined and validated by (None: the generic
    # ``roadside.bench.mining.Rules``)
    mining_rules: str | Callable | None = None
    description: str = ""
    title: str = ""  # how tables and pages name the family ("": its name)
    hand_placed_suite: str | None = None  # the suite of its hand-placed scenarios (None: none)
    hand_placed: tuple[str, ...] = ()  # their scenario names, in table order
    # (suite, seeds, per_kind, victim, rules, log=Counter, progress=callable) → instance dicts
    miner: str | Callable | None = None
    mining_victim: str | None = None  # the zoo victim whose clean drive is mined (None: default_victim)
    mining_seed_key: str = "seeds"  # the suite file's key for the miner's seed range
    suites: tuple[MinedSuite, ...] = ()  # its mined suites, ``<name>-<split>`` each
    suites_dir: Path | None = None  # where its suite files are (None: the package's envs/suites/)
    training_course: str | Callable | None = None  # (DaggerArgs) → roadside.baselines.dagger.Course
    road_frames: str | Callable | None = None  # (env) → centre (N, 2), unit ahead (N, 2), half width (N,)
    entry_point: str | None = None  # "module:Class" of the env, registered under env_id (None: registered elsewhere)
    metrics: str | None = None  # a module that registers the family's own metrics (imported on first use)
    target_image: str | Callable | None = None  # (scenario) → uint8 frame (None: the view at the target pose)
    target_distance: str | Callable | None = None  # (scenario, position, infos) → float (None: to the target pose)

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"family name {self.name!r} is not accepted; use lower-case letters, digits, '-', '_' or '.'")
        if not isinstance(self.env_id, str) or not self.env_id:
            raise ValueError(f"family {self.name!r}: env_id {self.env_id!r} must be a non-empty string")
        if self.hand_placed and not self.hand_placed_suite:
            raise ValueError(f"family {self.name!r}: hand_placed {self.hand_placed!r} needs a hand_placed_suite name")
        if not all(isinstance(s, MinedSuite) for s in self.suites):
            raise ValueError(f"family {self.name!r}: suites {self.suites!r} are not accepted; expected MinedSuite values")
        object.__setattr__(self, "scenario_files", tuple(Path(p) for p in self.scenario_files))
        object.__setattr__(self, "hand_placed", tuple(self.hand_placed))
        object.__setattr__(self, "suites", tuple(self.suites))
        object.__setattr__(self, "title", self.title or self.name)
        if self.suites_dir is not None:
            object.__setattr__(self, "suites_dir", Path(self.suites_dir))

    def make_driver(self, target_speed: float):
        """A fresh warm-up driver capped at ``target_speed``."""
        return resolve(self.warmup_driver, f"family {self.name!r} warmup_driver")(target_speed=target_speed)

    def road_surface(self, env) -> Any:
        """The road surface of ``env`` as convex world polygons ``(K, V, 2)``."""
        return resolve(self.road_quads, f"family {self.name!r} road_quads")(env)

    def make_stacker(self):
        """A fresh frame stacker of the victims' observation pipeline."""
        return resolve(self.observation, f"family {self.name!r} observation")()

    def mined_suites(self) -> dict[str, MinedSuite]:
        """Its mined suites by name (``<name>-<split>``), in declaration order."""
        return {f"{self.name}-{s.split}": s for s in self.suites}

    def miner_victim(self) -> str | None:
        """The zoo victim whose clean drive its suites are mined from."""
        return self.mining_victim or self.default_victim

    def make_miner(self) -> Callable:
        """The suite miner; ``ValueError`` if the family has none."""
        return resolve(self._needs("miner", "mines no suites"), f"family {self.name!r} miner")

    def make_rules(self):
        """A fresh instance of its declared mining rules, or None (the miner's own default)."""
        return None if self.mining_rules is None else resolve(self.mining_rules, f"family {self.name!r} mining_rules")()

    def make_course(self, args):
        """The BC + DAgger course (``roadside.baselines.dagger.Course``) of ``args``."""
        ref = self._needs("training_course", "has no training course")
        return resolve(ref, f"family {self.name!r} training_course")(args)

    def road_frames_of(self, env) -> tuple[Any, Any, Any]:
        """The road of ``env`` as centre points ``(N, 2)``, unit directions ``(N, 2)`` and half widths ``(N,)``."""
        ref = self._needs("road_frames", "has no road frames (no roadside placement)")
        return resolve(ref, f"family {self.name!r} road_frames")(env)

    def load_metrics(self) -> None:
        """Import the module that registers its own metrics (``metrics``), if it has one."""
        if self.metrics is not None:
            try:
                importlib.import_module(self.metrics)
            except ImportError as exc:
                raise ValueError(f"family {self.name!r} metrics module {self.metrics!r} cannot be imported: "
                                 f"{type(exc).__name__}: {exc}") from None

    def references(self) -> dict[str, str | Callable]:
        """Every lazy reference it sets, by ``REFERENCE_LAYERS`` key (unset ones left out)."""
        out = {}
        for key in REFERENCE_LAYERS:
            obj: Any = self
            for part in key.split("."):
                obj = getattr(obj, part, None) if obj is not None else None
            if obj is not None:
                out[key] = obj
        return out

    def _needs(self, what: str, missing: str):
        ref = getattr(self, what)
        if ref is None:
            raise ValueError(f"family {self.name!r} {missing}: its {what} is not set")
        return ref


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
    # The caller's module: the family's own module, where its name may be written as a literal
    # (tests/test_family_names.py derives a family's own modules from it and its references).
    caller = sys._getframe(1).f_globals.get("__name__", "")
    if old is None or old != family:  # a repeated registration keeps the first module
        _ORIGIN[family.name] = "" if caller == __name__ else caller  # "": an entry point's Family
    _generation += 1  # its scenario files are read on next use
    gym = sys.modules.get("gymnasium")
    if family.entry_point and gym is not None and family.env_id not in gym.registry:
        gym.register(id=family.env_id, entry_point=family.entry_point, max_episode_steps=1000)
    return family


def unregister_family(name: str) -> None:
    """Remove a family (tests register toy families and clean up)."""
    global _generation
    _FAMILIES.pop(name, None)
    _ORIGIN.pop(name, None)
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


def registered_by(name: str) -> str:
    """The module that registered the family ``name`` ("" if unknown, e.g. an entry point
    whose value is a ``Family``)."""
    get_family(name)
    return _ORIGIN.get(name, "")


def default_family() -> str:
    """The family a command runs when none is named: the first registered (``import
    roadside`` registers the thesis's CarRacing first)."""
    names = list_families()
    if not names:
        raise LookupError("no env family is registered")
    return names[0]


def family_order(name: str) -> tuple[int, str]:
    """A sort key: registered families in registration order, then unknown names (entries
    of a family whose package is not installed) alphabetically."""
    names = list_families()
    return (names.index(name), "") if name in names else (len(names), name)


def family_title(name: str) -> str:
    """How tables and pages name a family: its ``title``, or the name itself if unknown."""
    return _FAMILIES[name].title if name in registered() else name
