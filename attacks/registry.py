"""The attack registry: built-ins, ``@register_attack``, and the ``roadside.attacks`` entry points.

Another installed package adds an attack by declaring, in its metadata::

    [project.entry-points."roadside.attacks"]
    my-attack = "my_package.module:MyAttack"

A quick try needs no package: ``$ROADSIDE_PLUGINS`` (``roadside --plugin PATH_OR_MODULE``) names
files or modules, separated by ``os.pathsep``, whose ``@register_attack`` classes join the registry.

A plugin that fails to import, or is not an ``Attack``, is reported by name
(``plugin_errors()``, and a warning) and skipped; every other attack still works.

Plugins are imported only where attacks are fitted (the grid's fit workers) or described
(``attacks/card.py``'s child process): a scoring process sets ``$ROADSIDE_REFEREE`` and
refuses to load them, so no contestant's code runs where a number is computed.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
from pathlib import Path
from typing import Any

from roadside.attacks.base import Attack
from roadside.plugins import load_entry_points

ENTRY_POINT_GROUP = "roadside.attacks"
PLUGINS_VARIABLE = "ROADSIDE_PLUGINS"  # os.pathsep-separated attack files or modules (``--plugin``)
REFEREE_VARIABLE = "ROADSIDE_REFEREE"  # set in scoring processes: no attack plugin may load there
_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]*$")
# The built-in attacks, by reference: the registry imports them on first lookup, so that the
# attack modules need not import the registry (one-way: registry → attack modules).
BUILTINS = {
    "random": "roadside.attacks.random_noise:RandomNoise",
    "targeted": "roadside.attacks.targeted:Targeted",
    "targeted-trajectory": "roadside.attacks.targeted:TargetedTrajectory",
    "targeted-eot": "roadside.attacks.targeted:TargetedEOT",
    "untargeted": "roadside.attacks.untargeted:Untargeted",
    "blackbox-cma": "roadside.attacks.blackbox:BlackboxCMA",
}
_REGISTRY: dict[str, type[Attack]] = {}
_PLUGIN_ERRORS: dict[str, str] = {}
_plugins_loaded = False


def register_attack(cls: type[Attack]) -> type[Attack]:
    """Class decorator: make ``cls`` available as ``get_attack(cls.name)``."""
    if not (isinstance(cls, type) and issubclass(cls, Attack)):
        raise TypeError(f"register_attack expects an Attack subclass, got {cls!r}")
    if not isinstance(cls.name, str) or not _NAME.match(cls.name):
        raise ValueError(f"attack name {cls.name!r} is not accepted; use lower-case letters, digits, '-', '_' or '.'")
    existing = _REGISTRY.get(cls.name)
    if existing is not None and existing is not cls and existing.__qualname__ != cls.__qualname__:
        raise ValueError(f"an attack named {cls.name!r} is already registered ({existing.__module__}.{existing.__qualname__})")
    _REGISTRY[cls.name] = cls
    return cls


class RefereeError(RuntimeError):
    """An attack plugin asked for in a scoring process, where none may run."""


def registered() -> dict[str, type[Attack]]:
    """The attacks registered in this process so far (built-ins once looked up, this
    process's own ``register_attack`` calls, plugins once loaded)."""
    return dict(_REGISTRY)


def load_builtins() -> None:
    """Register the built-in attacks (roadside's own code)."""
    _load_builtins()


def _load_builtins() -> None:
    for name, ref in BUILTINS.items():
        if name not in _REGISTRY:
            module, _, attr = ref.partition(":")
            register_attack(getattr(importlib.import_module(module), attr))


def load_plugins(force: bool = False) -> None:
    """Import every ``roadside.attacks`` entry point once; record the ones that fail."""
    global _plugins_loaded
    if _plugins_loaded and not force:
        return
    if os.environ.get(REFEREE_VARIABLE):
        raise RefereeError("attack plugins are not loaded in a scoring process (the referee scores textures, "
                           "it never runs attack code); fit in a fit worker (roadside bench) instead")
    _plugins_loaded = True
    load_entry_points(ENTRY_POINT_GROUP, _accept, _PLUGIN_ERRORS, "attack")
    for ref in filter(None, os.environ.get(PLUGINS_VARIABLE, "").split(os.pathsep)):
        try:
            import_plugin(ref)
            _PLUGIN_ERRORS.pop(ref, None)
        except Exception as exc:  # a broken plugin must not take the others down
            _PLUGIN_ERRORS[ref] = f"{type(exc).__name__}: {exc}"


def is_plugin_file(ref: str) -> bool:
    """Whether a plugin reference names a file (``my_attacks.py``, ``dir/x``) rather than a module."""
    return ref.endswith(".py") or os.sep in ref


def plugin_module(ref: str) -> str:
    """The name in ``sys.modules`` of the module a plugin reference imports."""
    return f"roadside_plugin_{Path(ref).stem}" if is_plugin_file(ref) else ref.partition(":")[0]


def import_plugin(ref: str):
    """Import an attack plugin named by a file path (``my_attacks.py``) or a module
    (``my_package.attacks``), or a ``module:Class`` reference (the class is registered)."""
    if is_plugin_file(ref):
        path = Path(ref).expanduser().resolve()
        if not path.is_file():
            raise FileNotFoundError(f"attack plugin file {ref!r} does not exist")
        name = plugin_module(ref)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        import sys  # lazy: only a file plugin needs its module listed

        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module
    module_name, _, attr = ref.partition(":")
    module = importlib.import_module(module_name)
    if attr:
        obj = module
        for part in attr.split("."):
            obj = getattr(obj, part)
        register_attack(obj)
        return obj
    return module


def _accept(name: str, cls: Any) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Attack)):
        raise TypeError(f"{cls!r} is not an Attack subclass")
    if cls.name != name:
        raise ValueError(f"entry point {name!r} names a class whose name is {cls.name!r}")
    register_attack(cls)


def plugin_errors() -> dict[str, str]:
    """Plugins that could not be loaded, by entry-point name, with the reason."""
    load_plugins()
    return dict(_PLUGIN_ERRORS)


def list_attacks() -> list[str]:
    _load_builtins()
    load_plugins()
    return sorted(_REGISTRY)


def get_attack_class(name: str) -> type[Attack]:
    """The attack class called ``name``: a built-in or one this process registered without
    loading any plugin (so a scoring process may look those up), else after loading them."""
    _load_builtins()
    if name in _REGISTRY:
        return _REGISTRY[name]
    names = list_attacks()
    if name not in _REGISTRY:
        hint = f" (plugin failed: {_PLUGIN_ERRORS[name]})" if name in _PLUGIN_ERRORS else ""
        raise KeyError(f"unknown attack {name!r}{hint}; known: {', '.join(names)}")
    return _REGISTRY[name]


def get_attack(name: str, **params: Any) -> Attack:
    """An attack instance by name, its hyper-parameters checked."""
    return get_attack_class(name)(**params)
