"""Loading another package's extensions from an entry-point group, one broken plugin at a time.

The attacks (``roadside.attacks``) and the env families (``roadside.families``) are
extended the same way: every entry point of the group is loaded and handed to the
registry's ``accept``; one that fails is recorded by name with the reason, and warned
about, and every other plugin still loads. Imports nothing of ``roadside``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any


def load_entry_points(group: str, accept: Callable[[str, Any], None], errors: dict[str, str], what: str) -> None:
    """Load every entry point of ``group``; ``accept(name, obj)`` registers (or raises)."""
    import importlib.metadata  # lazy: scanning the installed packages is ~40 ms, paid on first lookup

    for ep in importlib.metadata.entry_points(group=group):
        try:
            accept(ep.name, ep.load())
            errors.pop(ep.name, None)
        except Exception as exc:  # a broken plugin must not take the others down
            errors[ep.name] = f"{type(exc).__name__}: {exc}"
            warnings.warn(f"{what} plugin {ep.name!r} ({ep.value}) skipped: {type(exc).__name__}: {exc}", stacklevel=3)
