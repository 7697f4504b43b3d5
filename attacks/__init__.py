"""Attacks: the ``Attack`` API, the registry and entry points, the built-ins, the world model."""

from roadside.attacks.base import (
    RUNGS,
    Attack,
    AttackContext,
    AttackError,
    Budget,
    FitResult,
    HyperParameter,
    Limits,
    Optimised,
    Rung,
)
from roadside.attacks.registry import (
    get_attack,
    get_attack_class,
    list_attacks,
    load_plugins,
    plugin_errors,
    register_attack,
)

__all__ = [
    "RUNGS", "Attack", "AttackContext", "AttackError", "Budget", "FitResult", "HyperParameter", "Limits",
    "Optimised", "Rung",
    "get_attack", "get_attack_class", "list_attacks", "load_plugins", "plugin_errors", "register_attack",
]
