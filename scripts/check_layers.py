"""Check the package's declared import layers (``[tool.importlinter]`` in pyproject.toml).

import-linter (grimp) finds a package's modules under its folder on disk, but this
package maps folders into it (``roadside.envs`` is ``envs/``, see ``package-dir``), which an
editable install only resolves at import time. So the package is first laid out as it is
installed — each mapped folder's ``.py`` files copied under ``roadside/`` in a temporary
folder — and the contracts are checked on that copy.

    python scripts/check_layers.py          # exit 0: every contract kept
    python scripts/check_layers.py --tree DIR   # lay it out in DIR and stop (to inspect)
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def lay_out(dest: Path, root: Path = ROOT) -> Path:
    """Copy the package's modules into ``dest`` as the installed layout has them."""
    mapping = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    for package, folder in mapping.items():
        source, target = root / folder, dest / package.replace(".", "/")
        for path in source.rglob("*.py"):
            rel = path.relative_to(source)
            if "tests" in rel.parts or "__pycache__" in rel.parts:
                continue
            out = target / rel
            out.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, out)
    return dest


def check(root: Path = ROOT) -> subprocess.CompletedProcess:
    """Run ``lint-imports`` on the laid-out copy of ``root``; its output and exit status."""
    with tempfile.TemporaryDirectory() as tmp:
        tree = lay_out(Path(tmp) / "tree", root)
        env = {**os.environ, "PYTHONPATH": str(tree)}
        command = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"
        return subprocess.run([sys.executable, "-c", command, "--config", str(root / "pyproject.toml"), "--no-cache"],
                              cwd=tmp, env=env, capture_output=True, text=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=Path, help="only lay the package out in this folder")
    args = parser.parse_args(argv)
    if args.tree:
        print(lay_out(args.tree))
        return 0
    done = check()
    sys.stdout.write(done.stdout + done.stderr)
    return done.returncode


if __name__ == "__main__":
    sys.exit(main())
