"""Run a function right after a module is imported, wherever that import happens.

Used for what must be set up on a heavy library without importing it early: the numerics
profile configures torch and OpenCV as they load, and ``import roadside`` registers its
gymnasium ids as gymnasium loads — so that ``roadside --help`` loads neither.
"""

from __future__ import annotations

import importlib.abc
import sys
from collections.abc import Callable
from types import ModuleType

_AFTER: dict[str, list[Callable[[ModuleType], None]]] = {}


def after_import(name: str, callback: Callable[[ModuleType], None]) -> None:
    """Call ``callback(module)`` once ``name`` is imported: now, if it already is."""
    if name in sys.modules:
        callback(sys.modules[name])
        return
    if not any(isinstance(f, _Hook) for f in sys.meta_path):
        sys.meta_path.insert(0, _Hook())
    _AFTER.setdefault(name, []).append(callback)


class _Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname not in _AFTER:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None and spec.loader is not None:
                spec.loader = _Then(spec.loader, fullname)
                return spec
        return None


class _Then(importlib.abc.Loader):
    def __init__(self, loader, name: str):
        self._loader, self._name = loader, name

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module):
        self._loader.exec_module(module)
        # cv2's package replaces itself with its native module while it loads
        for callback in _AFTER.pop(self._name, []):
            callback(sys.modules.get(self._name, module))

    def __getattr__(self, item):  # get_resource_reader, is_package, ... of the real loader
        return getattr(self._loader, item)
