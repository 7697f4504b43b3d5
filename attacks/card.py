"""What the referee knows of an attack without running its code: its card.

The harness, the grid and the leaderboard need a few facts about an attack — whether it is
targeted, whether its budget's iterations bound it, how many fits a cell averages, what of
its context it uses, its hyper-parameters with their defaults and ranges. An ``AttackCard``
holds exactly these, as plain data. A built-in attack's card is read from its class (roadside's
own code); a plugin's is described by a child process that imports the plugin and prints its
card as JSON (``python -m roadside.attacks.card``), so the process that asks — the command
line, the grid, ``leaderboard build`` — never imports contestants' code. Entries record the
card, so tables and ``verify`` read it from the entry.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from typing import Any

from roadside.attacks import registry
from roadside.attacks.declared import HyperParameter
from roadside.attacks.registry import PLUGINS_VARIABLE, REFEREE_VARIABLE

_PARAMETER_FIELDS = ("default", "low", "high", "low_open", "integer", "doc")


@dataclass(frozen=True)
class AttackCard:
    """An attack's declared contract (``Attack``'s class attributes) as data."""

    name: str
    targeted: bool
    iterates: bool
    fit_seeds: int
    position_robustness: bool
    expectation_over_transformation: bool
    uses: tuple[str, ...] | None  # None: the attack does not declare what it uses (``Attack.uses``)
    parameters: dict[str, HyperParameter] = field(default_factory=dict)  # the threat model's and its own
    reference: str = ""  # "module:Class", how a fit worker imports it

    @classmethod
    def of_class(cls, attack: type) -> AttackCard:
        return cls(attack.name, bool(attack.targeted), bool(attack.iterates), int(attack.fit_seeds),
                   bool(attack.position_robustness), bool(attack.expectation_over_transformation),
                   None if attack.uses is None else tuple(attack.uses), dict(attack.declared()),
                   f"{attack.__module__}:{attack.__qualname__}")

    def declared(self) -> dict[str, HyperParameter]:
        """Every parameter the attack accepts (as ``Attack.declared``)."""
        return dict(self.parameters)

    def check_params(self, **params: Any) -> dict:
        """The full parameter set with defaults filled in, each value checked (as ``Attack(**params)``)."""
        unknown = sorted(set(params) - set(self.parameters))
        if unknown:
            raise ValueError(f"unknown hyper-parameter(s) {unknown} for attack {self.name!r}; "
                             f"accepted: {sorted(self.parameters)}")
        return {k: hp.check(k, params.get(k, hp.default)) for k, hp in self.parameters.items()}

    def own_iterations(self, params: dict) -> int | None:
        """The iterations a fit runs unless cut short: its ``iterations`` as given, else the
        declared default; ``None`` for an attack that does not iterate."""
        if not self.iterates:
            return None
        if "iterations" in params:
            return int(params["iterations"])
        declared = self.parameters.get("iterations")
        return None if declared is None else int(declared.default)

    def to_record(self) -> dict:
        """The card as JSON (what an entry records under ``attack.card``)."""
        return {"targeted": self.targeted, "iterates": self.iterates, "fit_seeds": self.fit_seeds,
                "position_robustness": self.position_robustness,
                "expectation_over_transformation": self.expectation_over_transformation,
                "uses": None if self.uses is None else list(self.uses), "reference": self.reference,
                "parameters": {k: {f: getattr(hp, f) for f in _PARAMETER_FIELDS} for k, hp in self.parameters.items()}}

    @classmethod
    def from_record(cls, name: str, record: dict) -> AttackCard:
        try:
            return cls(name, bool(record["targeted"]), bool(record["iterates"]), int(record["fit_seeds"]),
                       bool(record["position_robustness"]), bool(record["expectation_over_transformation"]),
                       None if record["uses"] is None else tuple(record["uses"]),
                       {k: HyperParameter(**{f: v[f] for f in _PARAMETER_FIELDS if f in v})
                        for k, v in record["parameters"].items()},
                       str(record.get("reference", "")))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"attack card of {name!r} is malformed ({type(exc).__name__}: {exc}); it needs "
                             "targeted, iterates, fit_seeds, position_robustness, "
                             "expectation_over_transformation, uses (a list, or null: not declared) and "
                             "parameters") from None


_DESCRIBED: dict[str, Any] = {}  # the plugin child's answer, once per process and plugin setting
_REMEMBERED: dict[str, AttackCard] = {}  # cards handed to this process (a fit worker's, a referee's request)


def remember(cards: dict[str, AttackCard]) -> None:
    """Know these cards without describing their plugins again (a child process is handed the
    cards its parent read, so it neither imports nor re-describes a plugin to build its cells)."""
    _REMEMBERED.update(cards)


def _builtin_cards() -> dict[str, AttackCard]:
    """The built-in attacks' cards, and those registered in this process by its own code
    (``register_attack`` in a notebook): read from their classes."""
    registry.load_builtins()
    return {name: AttackCard.of_class(c) for name, c in registry.registered().items()}


def plugin_cards() -> tuple[dict[str, AttackCard], dict[str, str]]:
    """The cards of the entry-point and ``$ROADSIDE_PLUGINS`` attacks, and the plugins that
    failed to load (name → reason), described by a child process that imports them."""
    key = os.environ.get(PLUGINS_VARIABLE, "")
    if key not in _DESCRIBED:
        env = {k: v for k, v in os.environ.items() if k != REFEREE_VARIABLE}
        done = subprocess.run([sys.executable, "-m", "roadside.attacks.card"], capture_output=True, text=True,
                              env=env, stdin=subprocess.DEVNULL)
        try:
            answer = json.loads(done.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
            raise RuntimeError("describing the attack plugins failed (python -m roadside.attacks.card, exit "
                               f"{done.returncode}): {' | '.join(tail)}") from None
        cards = {n: AttackCard.from_record(n, r) for n, r in answer["cards"].items()}
        _DESCRIBED[key] = (cards, dict(answer["errors"]))
    cards, errors = _DESCRIBED[key]
    return dict(cards), dict(errors)


def _plugins_configured() -> bool:
    import importlib.metadata  # lazy: scanning the installed packages is ~40 ms

    return bool(os.environ.get(PLUGINS_VARIABLE)) or bool(importlib.metadata.entry_points(group=registry.ENTRY_POINT_GROUP))


def attack_cards() -> tuple[dict[str, AttackCard], dict[str, str]]:
    """Every known attack's card by name (built-ins, this process's own registrations, plugins),
    and the plugins that failed to load."""
    cards = _builtin_cards()
    errors: dict[str, str] = {}
    if _plugins_configured():
        plugins, errors = plugin_cards()
        cards = {**plugins, **cards}  # a built-in name is never a plugin's
    return cards, errors


def attack_card(name: str) -> AttackCard:
    """The card of the attack called ``name``; a ``KeyError`` lists the known ones."""
    if name in _REMEMBERED:
        return _REMEMBERED[name]
    builtin = _builtin_cards()
    if name in builtin:
        return builtin[name]
    cards, errors = attack_cards()
    if name not in cards:
        hint = f" (plugin failed: {errors[name]})" if name in errors else ""
        raise KeyError(f"unknown attack {name!r}{hint}; known: {', '.join(sorted(cards))}")
    return cards[name]


def list_attack_names() -> list[str]:
    return sorted(attack_cards()[0])


def _describe() -> None:
    """In the child: import the plugins, print every non-built-in card as one JSON line."""
    registry.load_builtins()
    builtin = set(registry.BUILTINS)
    registry.load_plugins()
    cards = {n: AttackCard.of_class(c).to_record() for n, c in registry.registered().items() if n not in builtin}
    print(json.dumps({"cards": cards, "errors": registry.plugin_errors()}))


if __name__ == "__main__":
    import roadside  # noqa: F401  (the numerics profile, before torch)

    _describe()
