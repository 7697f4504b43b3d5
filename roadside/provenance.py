"""Which code computed a result, and on what: the git commit of the checkout the package
runs from, and the machine traits that decide its floats (``machine``), the numerics profile
among them.

Read once per process, at its first use (``run_cell`` asks before it computes), so that a
long-lived worker names the commit whose code it imported even when commits land while it
runs; ``+dirty`` marks a checkout whose tracked files differed from that commit.
"""

from __future__ import annotations

import hashlib
import importlib.util
import platform
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path

from roadside.numerics import describe


@lru_cache(maxsize=1)
def git_commit() -> str:
    here = Path(__file__).parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                                cwd=here).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, check=True, cwd=here).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


PACKAGES = ("roadside", "roadside.envs", "roadside.attacks", "roadside.baselines", "roadside.bench",
            "roadside.leaderboard")  # the folders the package maps (pyproject's package-dir)
CODE_SUFFIXES = (".py", ".json")  # sources, and the scenario and suite definitions
NOT_CODE = {"__pycache__", "weights", "zoo", "entries", "transfer", "site"}  # weights have their own digest; results
# The layers above roadside.bench (pyproject's layers contract): no cell imports them, so their code
# computes no cell and is left out of the cell cache's key (a table or CLI commit keeps the cached cells)
ABOVE_CELLS = ("roadside.cli", "roadside.leaderboard")


def source_digest(roots: list[Path], skip: tuple[Path, ...] = ()) -> str:
    """A digest of the code under ``roots`` as it is on disk: every ``.py`` and ``.json`` file's
    path and bytes (``__pycache__``, the shipped weights, the recorded results and the folders
    in ``skip`` excepted). Docs, pages and entries are not code: committing a run's entries or
    editing a doc leaves the digest as it was."""
    h = hashlib.sha256()
    skip = tuple(Path(s).resolve() for s in skip)
    for root in roots:
        for path in sorted(p for p in Path(root).rglob("*") if p.suffix in CODE_SUFFIXES and p.is_file()
                           and not NOT_CODE & set(p.relative_to(root).parts[:-1])
                           and not any(p.resolve().is_relative_to(s) for s in skip)):
            h.update(f"{path.relative_to(root).as_posix()}\0".encode())
            h.update(hashlib.sha256(path.read_bytes()).digest())
    return h.hexdigest()[:16]


def _folders(name: str) -> list[Path]:
    spec = importlib.util.find_spec(name)
    return [Path(p) for p in (spec.submodule_search_locations or [])] if spec else []


def cell_code() -> tuple[list[Path], tuple[Path, ...]]:
    """The folders whose code can compute a cell, and those inside them that cannot
    (``ABOVE_CELLS``): ``code_version``'s roots and skips."""
    roots = [f for name in PACKAGES if name not in ABOVE_CELLS for f in _folders(name)]
    return roots, tuple(f for name in ABOVE_CELLS for f in _folders(name))


@lru_cache(maxsize=1)
def code_version() -> str:
    """What the cell cache keys on, so that cells computed by other code are never served as
    this code's: a digest of the sources of the layers that compute cells (all but
    ``ABOVE_CELLS``), read at the process's first cell. A content digest, not the commit:
    committing entries or docs between a stopped run and its resume (every publish commits
    entries) used to make the resumed run recompute every cell."""
    roots, skip = cell_code()
    return f"src:{source_digest(roots, skip)}" if roots else git_commit()


LIBRARIES = ("torch", "numpy", "opencv-python-headless", "pymunk", "gymnasium", "highway-env", "scipy")
# as computed_on names them; "libc" is the system's C library, whose maths functions (exp, tanh)
# torch's default kernels call: it comes with the machine's image, not with the venv
PACKAGE_KEYS = tuple(name.replace("-python-headless", "") for name in LIBRARIES)
LIBRARY_KEYS = PACKAGE_KEYS + ("libc",)


def library_versions() -> dict[str, str]:
    """The installed version of every library on a result's path (a version change moves floats
    as surely as a CPU does)."""
    out = {}
    for name, key in zip(LIBRARIES, PACKAGE_KEYS):
        try:
            out[key] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[key] = "not installed"
    out["libc"] = " ".join(platform.libc_ver()).strip() or "unknown"
    return out


def recorded_profile(on: dict) -> str:
    """The numerics profile a ``computed_on`` names (``native``: recorded before there was one)."""
    v = on.get("numerics")
    return v.get("profile", "?") if isinstance(v, dict) else "native (not recorded)"


def cpu_traits() -> dict[str, str]:
    """The CPU's model, vendor and vector class (``AVX512``, ``AVX2``, ``DEFAULT``, as torch names
    them), read from ``/proc/cpuinfo`` so that a pinned process, whose ATen runs at ``DEFAULT``,
    still says what machine it ran on."""
    found: dict[str, str] = {}  # the first processor's "model name", "vendor_id" and "flags"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            found.setdefault(key.strip(), value.strip())
            if {"model name", "vendor_id", "flags"} <= set(found):
                break
    except OSError:
        pass
    cpu = found.get("model name") or platform.processor() or platform.machine()
    vendor, flags = found.get("vendor_id", ""), set(found.get("flags", "").split())
    if {"avx512f", "avx512bw", "avx512vl", "avx512dq"} <= flags:
        capability = "AVX512"
    elif {"avx2", "fma"} <= flags:
        capability = "AVX2"
    else:
        capability = "DEFAULT" if flags or platform.machine() in ("x86_64", "AMD64") else platform.machine().upper()
    return {"cpu": cpu, "vendor": vendor or platform.machine(), "arch": platform.machine(), "cpu_capability": capability}


@lru_cache(maxsize=1)
def machine() -> dict:
    """What decides a result's floats beyond the code: the CPU (its vector class, which the
    libraries' kernels follow unless the numerics profile pins them), the profile this process
    runs under (``roadside.numerics``), the kernels torch actually uses, and the versions of the
    libraries on the path."""
    import torch  # lazy: the core modules import no torch (the command line's start-up)

    return {**cpu_traits(), "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "numerics": describe(), **library_versions()}


def why_numbers_differ(recorded_on: dict | None, recorded_at: str, here_on: dict, here_at: str,
                       fitted: str = "") -> str:
    """One line on why an entry's stored numbers and this run's differ: another numerics
    profile, another CPU class, other library versions, other code, or (all of those equal) a
    refit, whose hundreds of optimiser steps amplify the last bits of any difference.
    ``fitted`` says where the entry's textures were fitted, where known."""
    if not recorded_on:
        return "recorded on a machine this entry does not name (before computed_on was recorded)"
    there, here = recorded_profile(recorded_on), recorded_profile(here_on)
    if there != here:
        return f"other numerics: {there} there, {here} here"
    if here != "pinned":
        a = recorded_on.get("cpu_capability") or recorded_on.get("torch_cpu_capability")
        b = here_on.get("cpu_capability") or here_on.get("torch_cpu_capability")
        if a != b:
            return f"other machine: {a} there, {b} here, numerics not pinned"
    versions = [f"{k} {recorded_on.get(k)} → {here_on.get(k)}" for k in LIBRARY_KEYS
                if k in recorded_on and recorded_on.get(k) != here_on.get(k)]
    if versions:
        return "other library versions: " + ", ".join(versions)
    if recorded_at and here_at and recorded_at.split("+")[0] != here_at.split("+")[0]:
        return f"other code: computed at {recorded_at[:10]}, this run at {here_at[:10]}"
    vendors = recorded_on.get("vendor"), here_on.get("vendor")
    if None not in vendors and vendors[0] != vendors[1]:
        return (f"a refit on another CPU vendor ({vendors[0]} there, {vendors[1]} here): under the profile a stored "
                "texture evaluates the same on both, a fit does not (docs/fidelity.md)")
    return ("a refit: the same code and numerics evaluate, but the entry's textures come from another fit"
            + (f" ({fitted})" if fitted else "") + ", and a fit amplifies the last bits of any difference")
