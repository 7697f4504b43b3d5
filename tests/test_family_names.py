"""A family costs no edits elsewhere: no module names a registered family outside its own
modules, and no family's lazy reference hides an import against the layers.

- **Names.** Every ``.py`` file of the package (``roadside/``, ``envs/``, ``baselines/``,
  ``attacks/``, ``bench/`` but not ``bench/tests/``, ``leaderboard/``) and of ``scripts/`` is
  parsed, and every string literal equal to a registered family's name is a finding, unless
  the module is one of that family's own: the module that registered it
  (``registered_by``), its env's package (the gymnasium entry point of its ``env_id``), and
  the modules its ``"module:attr"`` references name (a reference left at its default, the
  shared frame stacker, makes no module a family's own). Derived from the ``Family``, not
  kept by hand: a family that names a new module owns it.
- **Layers.** Every registered family's references are resolved, and each must name a module
  of the layer that calls it (``REFERENCE_LAYERS``) or one below, in the order of
  ``[tool.importlinter]`` in ``pyproject.toml``: ``core ← envs ← baselines ← attacks ← bench
  ← leaderboard ← cli``.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.util
import tomllib
from pathlib import Path

import gymnasium as gym
import pytest

from roadside.envs.family import REFERENCE_LAYERS, Family, VictimTest, registered, registered_by, resolve

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


# --------------------------------------------------------------------------- the modules scanned
def scanned_modules() -> dict[str, Path]:
    """Module name → file, for the package as it is installed (``package-dir``) and ``scripts/``."""
    folders = {**PYPROJECT["tool"]["setuptools"]["package-dir"], "scripts": "scripts"}
    out = {}
    for package, folder in folders.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            rel = path.relative_to(ROOT / folder)
            if "tests" in rel.parts or "__pycache__" in rel.parts:
                continue
            parts = [package, *rel.with_suffix("").parts]
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _module_of(ref) -> str:
    return ref.partition(":")[0] if isinstance(ref, str) else ref.__module__


def own_modules(family: Family) -> set[str]:
    """The modules (and packages: their sub-modules too) where ``family``'s name may appear."""
    defaults = {f.name: f.default for f in dataclasses.fields(Family)}
    own = {registered_by(family.name)} - {""}
    spec = gym.registry.get(family.env_id)
    if spec is not None and isinstance(spec.entry_point, str):
        own.add(spec.entry_point.partition(":")[0])
    for key, ref in family.references().items():
        if "." not in key and ref == defaults.get(key):
            continue  # left at the shared default: nobody's own
        own.add(_module_of(ref))
    return own


def _owned(module: str, own: set[str]) -> bool:
    return any(module == m or module.startswith(m + ".") for m in own)


def literal_hits(source: str, names: set[str]) -> list[tuple[int, str]]:
    """(line, literal) of every string constant equal to one of ``names``."""
    return [(node.lineno, node.value) for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names]


def name_findings(sources: dict[str, str], families: dict[str, Family]) -> list[str]:
    """``module:line: 'name'`` for each family name written outside the family's own modules."""
    own = {name: own_modules(f) for name, f in families.items()}
    return [f"{module}:{line}: {name!r}" for module, source in sources.items()
            for line, name in literal_hits(source, set(families)) if not _owned(module, own[name])]


def test_no_module_names_a_registered_family_outside_its_own_modules():
    sources = {m: p.read_text() for m, p in scanned_modules().items()}
    assert "roadside.bench.harness" in sources and "scripts.mine_suites" in sources  # the scan sees the tree
    found = name_findings(sources, registered())
    assert not found, ("a family's name is written where the family should be asked (its Family field, "
                       f"or a module it names): {found}")


def test_the_name_check_finds_a_branch_on_a_family_name():
    """``if family == "highway"`` in the harness is found; in the family's own env package, in
    its registration module or in a module its references name, it is not."""
    families = registered()
    snippet = 'def pick(family):\n    if family == "highway":\n        return 1\n    return {"carracing": 2}\n'
    assert name_findings({"roadside.bench.harness": snippet}, families) == [
        "roadside.bench.harness:2: 'highway'", "roadside.bench.harness:4: 'carracing'"]
    assert name_findings({"scripts.some_script": snippet}, families)
    highway_own = {"roadside.envs.highway.env", "roadside.envs.families.highway", "roadside.bench.highway_mining"}
    assert name_findings({m: 'x = "highway"\n' for m in highway_own}, families) == []
    assert name_findings({"roadside.envs.highway.env": 'x = "carracing"\n'}, families) == [
        "roadside.envs.highway.env:1: 'carracing'"]  # one family's module is not another's
    assert name_findings({"roadside.envs.observation": 'x = "highway"\n'}, families)  # a shared default is nobody's
    assert literal_hits('"""highway roads"""\nf"{x} highway"\n', {"highway"}) == []  # prose is not a name


# --------------------------------------------------------------------------- the layers
def _layer_ranks() -> dict[str, int]:
    """Layer name → rank (0 the core) from the import-linter contract, and the core's modules."""
    contract = next(c for c in PYPROJECT["tool"]["importlinter"]["contracts"] if c["id"] == "layers")
    ranks = {}
    for rank, layer in enumerate(reversed(contract["layers"])):
        for module in layer.split(":"):
            module = module.strip()
            ranks[module] = rank
    return ranks


RANKS = _layer_ranks()
LAYER = {name.removeprefix("roadside."): rank for name, rank in RANKS.items()}


def layer_rank(module: str) -> int | None:
    """The rank of a module's layer; None outside the package (a plugin's or a test's module)."""
    if module != "roadside" and not module.startswith("roadside."):
        return None
    best = [(len(m), r) for m, r in RANKS.items() if module == m or module.startswith(m + ".")]
    if not best:
        raise AssertionError(f"module {module!r} is in no layer of the import-linter contract")
    return max(best)[1]


def back_arrows(family: Family) -> list[str]:
    """Each reference of ``family`` that names a module above the layer that calls it."""
    out = []
    for key, ref in family.references().items():
        assert callable(resolve(ref, f"family {family.name!r} {key}"))
        module, consumer = _module_of(ref), REFERENCE_LAYERS[key]
        rank = layer_rank(module)
        if rank is not None and rank > LAYER[consumer]:
            out.append(f"{family.name}.{key} -> {module} (called from {consumer})")
    return out


def test_every_lazy_reference_field_declares_the_layer_that_calls_it():
    fields = {f.name for f in dataclasses.fields(Family) if "Callable" in str(f.type)}
    nested = {f"{outer}.{f.name}" for outer in ("victim_test", "stress_test")
              for f in dataclasses.fields(VictimTest) if "Callable" in str(f.type)}
    assert fields | nested == set(REFERENCE_LAYERS)
    assert set(REFERENCE_LAYERS.values()) <= set(LAYER)


@pytest.mark.parametrize("name", sorted(registered()))
def test_every_registered_familys_references_resolve_and_point_down_the_layers(name):
    family = registered()[name]
    assert family.references(), "a family has at least a warm-up driver and a road surface"
    assert back_arrows(family) == []


def test_a_reference_up_a_layer_is_found():
    """The warm-up driver is called from the envs layer: one in ``roadside.baselines`` is a
    hidden back-arrow (as the built-in drivers were before they moved to ``envs``)."""
    hidden = Family(name="backwards", env_id="x/Y-v0", warmup_driver="roadside.baselines.expert:CarRacingExpert",
                    road_quads="roadside.envs.carracing.track:road_quads",
                    mining_rules="roadside.bench.mining:Rules")
    assert back_arrows(hidden) == ["backwards.warmup_driver -> roadside.baselines.expert (called from envs)"]
    assert layer_rank("roadside.exact") == 0 and layer_rank("roadside.cli.main") == LAYER["cli"]
    assert layer_rank("toy_family") is None
    assert importlib.util.find_spec("roadside.envs.carracing.driver") is not None
