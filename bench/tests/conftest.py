"""The benchmark's front door: ``pytest bench/ --benchmark`` runs everything at full size.

Without ``--benchmark`` the same tests run with tiny budgets as a smoke test (CI), and
pytest-benchmark's timings run each function once.
"""

from __future__ import annotations

import roadside  # noqa: F401  (first: pins the numerics profile before a test module imports torch)

import os  # noqa: E402

import pytest  # noqa: E402

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # reference envs import pygame; no window
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("roadside")
    group.addoption(
        "--benchmark", action="store_true", default=False,
        help="run the Roadside benchmark at full size (default: a quick smoke run)",
    )
    group.addoption("--bench-scenarios", nargs="+", default=None, help="scenarios of the grid (default: all CarRacing)")
    group.addoption("--bench-attacks", nargs="+", default=None, help="attacks of the grid (default: all registered)")
    group.addoption("--bench-victims", nargs="+", default=None, help="victims of the grid (default: all in the zoo)")
    group.addoption("--bench-seeds", type=int, default=None, help="evaluation seeds per cell (default 5; smoke 2)")
    group.addoption("--bench-iterations", type=int, default=None, help="iterations per fit (default 1000; smoke 2)")
    group.addoption("--bench-workers", type=int, default=None, help="local processes (default: all cores)")
    group.addoption("--bench-fit-speed", action="store_true", default=False,
                    help="the opt-in fit-speed benchmark at full size (bench/tests/test_bench_fit_speed.py)")
    group.addoption("--bench-fit-speed-out", default=None, help="write the fit-speed report (JSON) here")
    group.addoption("--bench-param", action="append", default=[], metavar="NAME=VALUE",
                    help="an attack hyper-parameter for every selected attack that declares it (repeatable)")


def pytest_configure(config: pytest.Config) -> None:
    if not config.getoption("--benchmark") and hasattr(config.option, "benchmark_disable"):
        config.option.benchmark_disable = True  # each timed function runs once


@pytest.fixture(scope="session")
def full(request: pytest.FixtureRequest) -> bool:
    """True under ``--benchmark``: full budgets and the speed targets asserted."""
    return bool(request.config.getoption("--benchmark"))
