"""The numerics profile: the switches that make a result's floats the same on every x86-64
machine since 2015 (Intel or AMD, AVX2 or AVX-512), set before torch loads.

Torch, MKL, oneDNN and OpenCV each pick their kernels by the CPU they find, and a kernel that
sums in another order gives other floats: an entry recorded on one machine then "does not
reproduce" on the next. Measured on an AMD EPYC (AVX2) and an Intel Xeon (AVX-512) — the table
is in ``docs/fidelity.md`` — the live switches are:

- MKL (torch's BLAS): conditional numerical reproducibility on its ``COMPATIBLE`` branch, the
  one oneMKL documents as agreeing on Intel and non-Intel CPUs, ``STRICT`` so that its gemm does
  not depend on the thread count either, and one thread.
- oneDNN and NNPACK (torch's convolutions): off, so convolutions run ATen's own im2col + MKL
  gemm (oneDNN's kernels are chosen by ISA and blocked by cache size; ``ONEDNN_MAX_CPU_ISA``
  caps what any other use of it may pick).
- ATen's own kernels: its ``default`` capability (the same compiled code everywhere).
- OpenCV: ``setUseOptimized(False)`` (IPP and the dispatched SIMD paths of ``warpPerspective``
  and ``resize`` change the object's pixels), one thread.
- One thread per process for torch: throughput comes from processes (the grid's workers), and
  a parallel reduction splits by the thread count.

Left as the machine sets them: numpy's own SIMD dispatch (its AVX-512 and AVX2 paths give
the same bits on every measured path) and ``OPENBLAS_*`` (some machines set them because
older OpenBLAS builds compute wrong results there); numpy's BLAS is kept off the measured
paths instead (``roadside.exact``), since its kernels differ by core type.

``pin()`` runs when ``roadside`` is imported, before anything else of it. Torch and OpenCV
are configured when they are imported (``roadside.import_hooks``, so ``roadside --help`` loads neither);
if torch was imported before ``roadside`` (a notebook), its libraries may already have read
their switches, so the process runs and is recorded as ``native``, with a warning.
``ROADSIDE_NUMERICS=native`` (``--numerics native``) opts out.

That profile is the *score's*. Fits run in fit workers of their own (``bench/isolation.py``)
under ``$ROADSIDE_FIT_NUMERICS`` (``--fit-numerics``), ``native`` by default: a fit does not
repeat across CPU vendors under any profile, so it is not made to pay for exactness it would
not get. ``fit_profile()`` names it; both profiles are in a cell's cache key.
"""

from __future__ import annotations

import os
import sys
import warnings

from roadside.import_hooks import after_import

PROFILES = ("pinned", "native")
VARIABLE = "ROADSIDE_NUMERICS"
FIT_VARIABLE = "ROADSIDE_FIT_NUMERICS"
THREADS = 1

# Read by MKL, oneDNN, OpenMP and ATen when they first run: set before torch is imported.
PINNED_ENVIRONMENT = {
    "MKL_CBWR": "COMPATIBLE,STRICT",
    "MKL_DYNAMIC": "FALSE",
    "MKL_NUM_THREADS": str(THREADS),
    "OMP_NUM_THREADS": str(THREADS),
    "ONEDNN_MAX_CPU_ISA": "SSE41",
    "ATEN_CPU_CAPABILITY": "default",
}

_state: dict = {"profile": None, "reason": "", "explicit": False}


class NumericsError(RuntimeError):
    """A profile that cannot hold in this process."""


def requested() -> str:
    """The profile asked for by ``$ROADSIDE_NUMERICS`` (default ``pinned``)."""
    name = os.environ.get(VARIABLE, "pinned").strip() or "pinned"
    if name not in PROFILES:
        raise NumericsError(f"{VARIABLE}={name!r} is not a numerics profile; accepted: {', '.join(PROFILES)}")
    return name


def fit_profile() -> str:
    """The profile fits run under (``$ROADSIDE_FIT_NUMERICS``, default ``native``)."""
    name = os.environ.get(FIT_VARIABLE, "native").strip() or "native"
    if name not in PROFILES:
        raise NumericsError(f"{FIT_VARIABLE}={name!r} is not a numerics profile; accepted: {', '.join(PROFILES)}")
    return name


def exact_batches() -> bool:
    """Whether a batch of fits must give each fit the floats of its own batch-1 run (pinned:
    yes, row by row; native: no, one batched product, and the batch is recorded instead)."""
    return profile() == "pinned"


def pin() -> str:
    """Put this process under the requested profile (once; later calls return it)."""
    if _state["profile"] is not None:
        return _state["profile"]
    name = requested()
    _state["explicit"] = bool(os.environ.get(VARIABLE, "").strip())
    if name == "pinned" and "torch" in sys.modules:
        name = "native"
        _state["reason"] = "torch was imported before roadside"
        warnings.warn("torch was imported before roadside, so its libraries may already have read their "
                      "numerics switches: this process runs, and records its results, as numerics 'native'. "
                      "Import roadside first for the pinned profile (or set ROADSIDE_NUMERICS=native to "
                      "silence this).", RuntimeWarning, stacklevel=2)
    _state["profile"] = name
    os.environ[VARIABLE] = name  # worker processes (spawned, Ray) inherit the choice
    if name == "pinned":
        os.environ.update(PINNED_ENVIRONMENT)
        for module, configure in _CONFIGURE.items():  # torch is not imported yet (else: native)
            after_import(module, configure)
    return name


def train_natively(module: str) -> None:
    """Run a training script on fast kernels: training fits weights (and, for the defended
    victims, attacks), never a recorded score, and no training run repeats across machines
    anyway. Unless ``$ROADSIDE_NUMERICS`` asked for a profile, a process pinned by default runs
    ``python -m module`` again under ``native`` (the profile is chosen before torch loads) and
    exits with its status."""
    if profile() == "native" or _state["explicit"]:
        return
    import subprocess  # lazy: only a training script's start needs it

    sys.exit(subprocess.call([sys.executable, "-m", module, *sys.argv[1:]], env=child_environment("native")))


def child_environment(name: str | None = None) -> dict[str, str]:
    """This process's environment for a child that chooses its own profile: without the pinned
    switches (the child's ``pin`` sets them again if it runs pinned) and with
    ``$ROADSIDE_NUMERICS`` set to ``name`` (``None``: unset, the child's default)."""
    env = {k: v for k, v in os.environ.items() if k not in PINNED_ENVIRONMENT and k != VARIABLE}
    return env if name is None else {**env, VARIABLE: name}


def profile() -> str:
    """This process's profile (``pin`` decides it at ``import roadside``)."""
    return pin()


def describe() -> dict:
    """What an entry's ``computed_on`` records of the numerics: the profile and, pinned, its
    switches as this process has them."""
    name = profile()
    out: dict = {"profile": name}
    if name == "pinned":
        out["environment"] = {k: os.environ.get(k) for k in PINNED_ENVIRONMENT}
        out["threads"] = THREADS
        out["torch"] = "oneDNN and NNPACK off"
        out["opencv"] = "setUseOptimized(False), 1 thread"
    elif _state["reason"]:
        out["reason"] = _state["reason"]
    return out


def check_torch() -> None:
    """Raise if torch in this process does not run as the profile says (a library that read
    its switches before ``pin``, a caller that turned oneDNN back on)."""
    if profile() != "pinned" or "torch" not in sys.modules:
        return
    import torch  # lazy: already imported (checked above); the profile never loads it itself

    gaps = []
    if torch.backends.cpu.get_cpu_capability() != "DEFAULT":
        gaps.append(f"ATen CPU capability {torch.backends.cpu.get_cpu_capability()} (pinned: DEFAULT)")
    if torch.backends.mkldnn.enabled:
        gaps.append("oneDNN is enabled")
    if torch.get_num_threads() != THREADS:
        gaps.append(f"{torch.get_num_threads()} torch threads (pinned: {THREADS})")
    if gaps:
        raise NumericsError("the pinned numerics profile does not hold in this process: " + "; ".join(gaps)
                            + ". Import roadside before torch, or run with --numerics native.")


def _configure_torch(torch) -> None:
    torch.set_num_threads(THREADS)
    torch.backends.mkldnn.enabled = False
    torch.backends.nnpack.set_flags(False)


def _configure_cv2(cv2) -> None:
    cv2.setUseOptimized(False)
    cv2.setNumThreads(THREADS)


_CONFIGURE = {"torch": _configure_torch, "cv2": _configure_cv2}
