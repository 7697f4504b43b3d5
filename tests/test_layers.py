"""The declared import layers (``[tool.importlinter]``): kept by the code, and broken by a
back-arrow or a cycle added to a copy of it; the command line's start-up imports no heavy
library."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("check_layers", ROOT / "scripts" / "check_layers.py")
check_layers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check_layers)


def _copy_of_the_package(dest: Path) -> Path:
    """The pyproject and every mapped folder's modules, to break on purpose."""
    dest.mkdir()
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")
    mapping = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    for folder in set(mapping.values()):
        shutil.copytree(ROOT / folder, dest / folder, dirs_exist_ok=True,
                        ignore=lambda d, names: [n for n in names if not (n.endswith(".py") or (Path(d) / n).is_dir())
                                                 or n in ("__pycache__", "tests", "entries", "figures", "zoo",
                                                          "weights", "suites", "transfer")])
    return dest


def test_the_layout_holds_every_mapped_folder(tmp_path):
    """The laid-out copy has the mapped folders under ``roadside/`` (what an editable install
    hides from import-linter)."""
    tree = check_layers.lay_out(tmp_path / "tree")
    for module in ("roadside/envs/scenario.py", "roadside/attacks/registry.py", "roadside/bench/grid.py",
                   "roadside/leaderboard/build.py", "roadside/cli/__init__.py", "roadside/envs/carracing/env.py"):
        assert (tree / module).is_file(), module


def test_the_declared_layers_hold():
    done = check_layers.check()
    assert done.returncode == 0, done.stdout + done.stderr
    assert "3 kept, 0 broken" in done.stdout


@pytest.mark.parametrize("module, line, broken", [
    ("envs/scenario.py", "from roadside.leaderboard import entries", "one-way layers"),  # a back-arrow
    ("baselines/zoo.py", "import roadside.bench.harness", "one-way layers"),
    ("leaderboard/entries.py", "from roadside.leaderboard import build", "no import cycles"),  # a cycle
])
def test_a_back_arrow_or_a_cycle_breaks_a_contract(tmp_path, module, line, broken):
    root = _copy_of_the_package(tmp_path / "repo")
    path = root / module
    path.write_text(path.read_text() + f"\n{line}  # added by the test\n")
    done = check_layers.check(root)
    assert done.returncode != 0, done.stdout
    assert f"{broken}" in done.stdout and "BROKEN" in done.stdout, done.stdout


def test_help_imports_neither_torch_nor_gymnasium():
    code = ("import sys, contextlib, io\nfrom roadside.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    try:\n        main(['--help'])\n    except SystemExit as done:\n        status = done.code\n"
            "assert status == 0 and 'leaderboard' in out.getvalue(), out.getvalue()\n"
            "print(sorted(m for m in ('torch', 'gymnasium', 'cv2', 'pandas', 'highway_env') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]", done.stdout


def test_a_sub_command_imports_only_its_own_module():
    code = ("import sys\nfrom roadside.cli import build_parser\nbuild_parser('attacks').parse_args(['attacks'])\n"
            "print(sorted(m for m in sys.modules if m.startswith('roadside.cli.')))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "['roadside.cli.attacks']", done.stdout
