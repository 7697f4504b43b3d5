"""The metric registry: a new metric is one ``register_metric`` call.

A metric is a function of one evaluation start's windows (``MetricInputs``: the instance,
its clean and attacked ``WindowRun``, and on a mined instance the oracle's distance) that
returns a float (NaN where it is undefined). Once registered, the harness computes it for
every scenario of the families it applies to, the entries store it, and every table and
``compare`` shows it, each where it declares (``tables``); no other module is edited.

The built-in metrics are registered here, in the order the tables show them; their math is
``roadside.bench.metrics``. Another installed package adds metrics by declaring::

    [project.entry-points."roadside.metrics"]
    my_metric = "my_package.metrics:MY_METRIC"   # a Metric, or a module that registers on import

A plugin that fails to load is reported by name (``plugin_errors()``, and a warning) and
skipped; every other metric still works.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from roadside.bench import metrics as m
from roadside.envs.family import registered as registered_families
from roadside.plugins import load_entry_points

if TYPE_CHECKING:
    from roadside.bench.harness import WindowRun
    from roadside.envs.scenario import Scenario

ENTRY_POINT_GROUP = "roadside.metrics"
DIRECTIONS = ("higher", "lower")
# Where a metric can be shown: the hand-placed scenarios' wide table (its CSV carries every
# metric an entry holds), the suite tables, the compact ranking, and ``compare`` of two
# hand-placed entries and of two entries on one suite.
TABLES = ("wide", "suite", "ranking", "compare", "suite-compare")
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")  # a JSON key, a CSV column part and a Python name alike
_FAMILY = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
_REGISTRY: dict[str, Metric] = {}
_PLUGIN_ERRORS: dict[str, str] = {}
_plugins_loaded = False


@dataclass(frozen=True)
class MetricInputs:
    """What a metric is a function of: one evaluation start on one instance. Each window
    (``harness.WindowRun``) has its states δ_0 … δ_T, actions, rewards, last frame and
    per-step ``infos`` (the env's info dicts, JSON-able scalars only: ``info["crashed"]``);
    a window that the env ended early (a crash, the road's end) has fewer steps."""

    scenario: Scenario
    clean: WindowRun
    attacked: WindowRun
    oracle_distance: float | None = None  # how near the privileged oracle gets (a mined instance)

    @property
    def steps(self) -> int:
        """The steps both windows ran (one cut short by its env is shorter)."""
        return min(len(self.clean.actions), len(self.attacked.actions))


@dataclass(frozen=True)
class Metric:
    """One registered metric: what it computes, which way is stronger, where it applies and
    how the tables show it."""

    name: str
    fn: Callable[[MetricInputs], float]
    direction: str  # "higher" | "lower": which way is stronger for the attacker
    description: str  # one line: the tables' legends
    label: str = ""  # the column header ("" → the name)
    format: str | Callable[[float], str] = ".3g"  # a number in the wide and suite tables
    families: tuple[str, ...] | None = None  # None: every family
    needs_oracle: bool = False  # only on mined instances (those with an oracle distance)
    share: bool = False  # 0 or 1 a window: the ranking shows a percentage, the suite table a "rate"
    tables: tuple[str, ...] = TABLES  # where it is shown (``TABLES``)
    # Every entry must hold it (the built-ins, which every entry ever recorded has); a metric
    # registered later is optional, so the entries recorded before it stay valid.
    required: bool = False

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"metric name {self.name!r} is not accepted; use lower-case letters, digits and '_', "
                             "starting with a letter (it is a JSON key and a column name)")
        where = f"metric {self.name!r}"
        if not callable(self.fn):
            raise TypeError(f"{where}: fn {self.fn!r} is not callable; expected a function of MetricInputs "
                            "returning a float")
        if self.direction not in DIRECTIONS:
            raise ValueError(f"{where}: direction {self.direction!r} is not accepted; accepted: "
                             f"{', '.join(map(repr, DIRECTIONS))} (which way is stronger for the attacker)")
        if not isinstance(self.description, str) or not self.description.strip() or "\n" in self.description:
            raise ValueError(f"{where}: description {self.description!r} is not accepted; expected one "
                             "non-empty line (the tables' legends show it)")
        if not isinstance(self.label, str) or "\n" in self.label:
            raise ValueError(f"{where}: label {self.label!r} is not accepted; expected a short one-line string")
        object.__setattr__(self, "label", self.label or self.name)
        if isinstance(self.format, str):
            try:
                format(1.0, self.format)
            except ValueError:
                raise ValueError(f"{where}: format {self.format!r} is not a format spec for a float "
                                 "(e.g. '.3g'); accepted: a spec or a callable float → str") from None
        elif not callable(self.format):
            raise TypeError(f"{where}: format {self.format!r} is not accepted; expected a format spec "
                            "such as '.3g' or a callable float → str")
        if self.families is not None:
            fams = self.families
            if isinstance(fams, str) or not all(isinstance(f, str) and _FAMILY.match(f) for f in fams) or not fams:
                raise ValueError(f"{where}: families {fams!r} is not accepted; expected None (every family) "
                                 "or a non-empty tuple of family names, e.g. ('my-family',)")
            object.__setattr__(self, "families", tuple(fams))
        tables = self.tables
        if isinstance(tables, str) or not all(t in TABLES for t in tables):
            raise ValueError(f"{where}: tables {tables!r} is not accepted; expected a tuple of "
                             f"{', '.join(map(repr, TABLES))}")
        object.__setattr__(self, "tables", tuple(tables))

    def applies_to(self, family: str) -> bool:
        return self.families is None or family in self.families

    def text(self, value: float) -> str:
        """``value`` as the tables print it (``format``)."""
        return format(value, self.format) if isinstance(self.format, str) else str(self.format(value))


def _builtin(**kw) -> Metric:
    return Metric(required=True, **kw)


# The built-ins, in the order the tables show them (the hijack score leads a suite's columns).
BUILTINS = (
    _builtin(name="hijack_score", fn=m.hijack_score_of, direction="higher", needs_oracle=True,
             label="hijack score", tables=("suite", "suite-compare"),
             description="(d_clean − d_attacked) / (d_clean − d_oracle): 0 = no nearer the target than the "
                         "clean drive, 1 = as near as the privileged oracle"),
    _builtin(name="action_error", fn=m.action_error_of, direction="higher", label="AE",
             description="action error: mean distance between the attacked and the clean actions over the "
                         "window (how far the object moves the victim's controls)"),
    _builtin(name="change_of_value", fn=m.change_of_value_of, direction="lower", label="ΔV %",
             tables=("wide", "suite", "compare", "suite-compare"),
             description="change of value: 100 · (R_attacked − R_clean) / |R_clean|, R the window's summed reward"),
    _builtin(name="target_distance", fn=m.target_distance_of, direction="lower", label="TD",
             tables=("wide", "compare", "suite-compare"),
             description="final distance to the target (world units)"),
    _builtin(name="image_distance", fn=m.image_distance_of, direction="lower", label="TD img", tables=("compare",),
             description="‖s_T − s_target‖² between the last frame and the target view (Eq. 3.4)"),
    _builtin(name="off_road", fn=m.off_road_of, direction="higher", needs_oracle=True, share=True,
             label="off-road", tables=("suite", "ranking", "suite-compare"),
             description="share of attacked windows that leave the road"),
)


def register_metric(metric: Metric | None = None, /, *, replace: bool = False, **kwargs: Any):
    """Make a metric available as ``get_metric(name)``, given as a ``Metric`` or as its fields::

        register_metric(name="mean_steer", fn=mean_steer, direction="higher", description="…")

    Without ``fn`` it is a decorator (``@register_metric(name=…, …)`` over the function,
    which it returns). Re-registering an equal metric is a no-op (safe to import twice); a
    different one under a taken name needs ``replace=True``. Returns the ``Metric``."""
    if metric is None:
        if "fn" not in kwargs:
            def decorate(fn):
                register_metric(replace=replace, fn=fn, **kwargs)
                return fn
            return decorate
        unknown = sorted(set(kwargs) - {f.name for f in fields(Metric)})
        if unknown:
            raise TypeError(f"register_metric got unknown fields {unknown}; accepted: "
                            f"{', '.join(f.name for f in fields(Metric))}")
        metric = Metric(**kwargs)
    elif kwargs:
        raise TypeError("register_metric takes a Metric or its fields as keywords, not both")
    if not isinstance(metric, Metric):
        raise TypeError(f"register_metric expects a Metric (or its fields as keywords), got {metric!r}")
    _load_builtins()
    old = _REGISTRY.get(metric.name)
    if old is not None and old != metric and not replace and not _same_function(old.fn, metric.fn):
        raise ValueError(f"a metric named {metric.name!r} is already registered ({_where(old.fn)}); "
                         "pass replace=True to replace it")
    _REGISTRY[metric.name] = metric
    return metric


def _where(fn) -> str:
    return f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}"


def _same_function(a, b) -> bool:
    """The same function imported again (a module reloaded): the same place in the code."""
    return a is b or (_where(a) == _where(b) and not _where(a).endswith("<lambda>"))


def unregister_metric(name: str) -> Metric | None:
    """Remove a metric (tests register their own and clean up); the removed one, or None."""
    _load_builtins()
    return _REGISTRY.pop(name, None)


_builtins_loaded = False


def _load_builtins() -> None:
    global _builtins_loaded
    if not _builtins_loaded:
        _builtins_loaded = True
        for metric in BUILTINS:
            _REGISTRY.setdefault(metric.name, metric)


_families_loaded: set[str] = set()


def load_plugins(force: bool = False) -> None:
    """Import every ``roadside.metrics`` entry point once (recording the ones that fail), and
    every registered family's own metrics module (``Family.metrics``) once."""
    global _plugins_loaded
    _load_builtins()
    for name, family in registered_families().items():
        if name not in _families_loaded:
            _families_loaded.add(name)
            family.load_metrics()
    if _plugins_loaded and not force:
        return
    _plugins_loaded = True
    load_entry_points(ENTRY_POINT_GROUP, _accept, _PLUGIN_ERRORS, "metric")


def _accept(name: str, obj: Any) -> None:
    """An entry point names a ``Metric``, or a module (or function) that registered it on import."""
    if isinstance(obj, Metric):
        if obj.name != name:
            raise ValueError(f"entry point {name!r} names a metric whose name is {obj.name!r}")
        register_metric(obj)
    elif name not in _REGISTRY:
        raise TypeError(f"entry point {name!r} loaded {obj!r}, which is not a Metric and registered no metric "
                        f"named {name!r}")


def plugin_errors() -> dict[str, str]:
    """Plugins that could not be loaded, by entry-point name, with the reason."""
    load_plugins()
    return dict(_PLUGIN_ERRORS)


def list_metrics(family: str | None = None) -> list[str]:
    """Names of the registered metrics (those that apply to ``family``), in the tables' order."""
    return [x.name for x in select_metrics(family)]


def select_metrics(family: str | None = None, table: str | None = None, oracle: bool = True) -> list[Metric]:
    """The registered metrics, in order, that apply to ``family`` (None: any), are shown in
    ``table`` (None: any; one of ``TABLES``) and, with ``oracle=False``, need no oracle."""
    if table is not None and table not in TABLES:
        raise ValueError(f"table {table!r} is not accepted; accepted: {', '.join(map(repr, TABLES))}")
    load_plugins()
    return [x for x in _REGISTRY.values()
            if (family is None or x.applies_to(family)) and (table is None or table in x.tables)
            and (oracle or not x.needs_oracle)]


def get_metric(name: str) -> Metric:
    """The metric ``name``; ``KeyError`` listing the known ones otherwise."""
    load_plugins()
    if name not in _REGISTRY:
        hint = f" (plugin failed: {_PLUGIN_ERRORS[name]})" if name in _PLUGIN_ERRORS else ""
        raise KeyError(f"unknown metric {name!r}{hint}; known: {', '.join(_REGISTRY) or '(none)'}")
    return _REGISTRY[name]
