"""The numerics profile: pinned in every process that imports roadside, the same bits whatever
kernels the CPU would otherwise pick, ``native`` on request and recorded as such; numpy's BLAS
kept off the measured paths."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import roadside  # noqa: F401  (pins this process)
from roadside import exact, numerics

# The kernels another machine's libraries would pick, forced here: an AVX2 machine's OpenBLAS,
# numpy, OpenCV and MKL (on an AVX2 machine the AVX-512 switches are no-ops and the others still
# move the native floats).
OTHER_CLASS = {
    "OPENBLAS_CORETYPE": "Haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENCV_CPU_DISABLE": "AVX512-SKX,AVX512-CLX,AVX_VNNI",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
}

PROBE = r"""
import hashlib, json, sys
import roadside
from roadside import numerics
from roadside.bench.harness import evaluate_texture
from roadside.attacks import get_attack
from roadside.attacks.worldmodel import load_world_model
from roadside.baselines import load_victim
from roadside.envs import get_scenario
import numpy as np
texture = np.random.default_rng(3).uniform(0, 0.9, (30, 25)).astype(np.float32)
m = evaluate_texture("left", "carracing-ppo-bc", texture, seeds=[0, 1])
fit = get_attack("targeted", iterations=3).run(get_scenario("left"), load_victim("carracing-ppo-bc"),
                                               load_world_model("carracing"), seed=0)
print(json.dumps({"profile": numerics.profile(), "per_seed": m.per_seed,
                  "texture": hashlib.sha256(fit.texture.tobytes()).hexdigest()}))
"""


def _probe(env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True,
                         env={**numerics.child_environment(), **env})
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_this_test_process_runs_pinned():
    import cv2
    import torch

    assert numerics.profile() == "pinned"
    numerics.check_torch()
    assert torch.backends.cpu.get_cpu_capability() == "DEFAULT"
    assert not torch.backends.mkldnn.enabled and torch.get_num_threads() == numerics.THREADS
    assert not cv2.useOptimized()
    assert all(os.environ[k] == v for k, v in numerics.PINNED_ENVIRONMENT.items())


def test_pinned_numbers_do_not_depend_on_the_kernels_the_cpu_offers():
    """The cross-class check that runs on one machine: the kernels another CPU class would pick
    (forced by the libraries' own switches) change the native floats, and not the pinned ones.
    Fit and evaluation both."""
    from roadside.provenance import cpu_traits

    pinned, pinned_other = _probe({}), _probe(OTHER_CLASS)
    native, native_other = _probe({"ROADSIDE_NUMERICS": "native"}), _probe({"ROADSIDE_NUMERICS": "native", **OTHER_CLASS})
    print(f"\nCPU: {cpu_traits()}")
    assert pinned["profile"] == "pinned" and native["profile"] == "native"
    assert pinned_other == pinned  # bit for bit, fit and evaluation
    traits = cpu_traits()
    if traits["cpu_capability"] == "AVX512" and traits["vendor"] == "GenuineIntel":
        # there the switches pick other kernels than native's (measured on an Intel Xeon), so the
        # check above could have failed; on an AMD EPYC of AVX-512 (Zen 5, 2026-12-24) they leave
        # this probe's native floats unchanged, ATen's own AVX2 kernels too (measured): the check
        # cannot fail there, and what does differ across vendors is a fit (scripts/trace_fit.py)
        assert native_other != native


def test_torch_imported_first_runs_native_and_says_so():
    code = "import torch, warnings\nwarnings.simplefilter('always')\nimport roadside\nfrom roadside import numerics\n" \
           "print(numerics.describe())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=numerics.child_environment())
    assert "'profile': 'native'" in out.stdout and "torch was imported before roadside" in out.stdout
    assert "import roadside first" in out.stderr.lower() or "Import roadside first" in out.stderr


def test_an_unknown_profile_is_refused_with_the_accepted_ones():
    out = subprocess.run([sys.executable, "-c", "import roadside"], capture_output=True, text=True,
                         env={**os.environ, "ROADSIDE_NUMERICS": "fast"})
    assert out.returncode != 0 and "ROADSIDE_NUMERICS='fast' is not a numerics profile; accepted: pinned, native" \
        in out.stderr
    from roadside.cli import main

    assert main(["scenarios", "--numerics", "fast"]) == 2


def test_computed_on_records_the_profile_the_cpu_and_the_library_versions():
    from roadside.provenance import LIBRARIES, machine

    on = machine()
    assert on["numerics"]["profile"] == "pinned" and on["numerics"]["environment"]["MKL_CBWR"] == "COMPATIBLE,STRICT"
    assert on["cpu_capability"] in ("AVX512", "AVX2", "DEFAULT") or on["arch"] != "x86_64"
    assert on["vendor"] and on["torch_cpu_capability"] == "DEFAULT"
    for lib in LIBRARIES:
        assert on[lib.replace("-python-headless", "")] not in ("", None)
    assert on["libc"].startswith("glibc ") or platform.system() != "Linux"  # the image's C library, beside the venv's


def test_a_refit_on_another_cpu_vendor_or_libc_is_named_as_such():
    """Under the profile a stored texture evaluates the same on an Intel and an AMD CPU but a
    fit does not (docs/fidelity.md): the explanation names the vendors, or the C library."""
    from roadside.provenance import machine, why_numbers_differ

    here = machine()
    other = "AuthenticAMD" if here["vendor"] == "GenuineIntel" else "GenuineIntel"
    line = why_numbers_differ({**here, "vendor": other}, "a" * 40, here, "a" * 40)
    assert line.startswith("a refit on another CPU vendor") and f"{other} there, {here['vendor']} here" in line
    assert why_numbers_differ(dict(here), "a" * 40, here, "a" * 40).startswith("a refit: the same code")
    line = why_numbers_differ({**here, "libc": "glibc 2.31"}, "a" * 40, here, "a" * 40)
    assert line == f"other library versions: libc glibc 2.31 → {here['libc']}"


def test_the_cache_key_holds_the_code_and_the_profile(monkeypatch):
    from roadside import provenance
    from roadside.bench.grid import Cell

    cell = Cell("left", "carracing-ppo-bc", "random", (), (0,), 1, 1, 0)
    key = cell.key()
    monkeypatch.setattr(numerics, "profile", lambda: "native")
    assert cell.key() != key  # another profile's cells are not this one's
    monkeypatch.undo()
    provenance.code_version.cache_clear()
    monkeypatch.setattr(provenance, "source_digest", lambda roots, skip=(): "0" * 16)
    try:
        assert cell.key() != key  # nor other code's
    finally:
        provenance.code_version.cache_clear()


def test_the_code_digest_covers_every_folder_the_package_maps():
    """``provenance.PACKAGES`` is pyproject's ``package-dir``: a mapped folder missing from it
    would be left out of the cache key, and cells computed by its old code served as new."""
    import tomllib

    from roadside.provenance import PACKAGES

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert sorted(PACKAGES) == sorted(pyproject["tool"]["setuptools"]["package-dir"])


def test_the_cell_code_is_every_layer_up_to_bench_and_none_above():
    """The cell cache leaves out the code of the layers above ``roadside.bench`` (the tables and
    the command line), which the layers contract keeps cells from importing; the list must be
    exactly those layers, and the folders of all the others (the core's among them) are read."""
    import tomllib

    from roadside import provenance

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    (layers,) = [c["layers"] for c in pyproject["tool"]["importlinter"]["contracts"] if c["id"] == "layers"]
    assert list(provenance.ABOVE_CELLS) == layers[:layers.index("roadside.bench")]
    roots, skip = provenance.cell_code()
    names = {p.name for p in roots}
    assert {"roadside", "envs", "attacks", "baselines", "bench"} <= names and "leaderboard" not in names
    assert sorted(p.name for p in skip) == ["cli", "leaderboard"]
    assert any(p.name == "cli" and p.parent.name == "roadside" for p in skip)


def test_the_code_digest_leaves_out_the_skipped_folders(tmp_path):
    from roadside.provenance import source_digest

    (tmp_path / "cli").mkdir()
    (tmp_path / "mod.py").write_text("x = 1\n")
    (tmp_path / "cli" / "main.py").write_text("y = 1\n")
    base = source_digest([tmp_path], skip=(tmp_path / "cli",))
    (tmp_path / "cli" / "main.py").write_text("y = 2\n")  # a CLI edit: the cells' code is the same
    assert source_digest([tmp_path], skip=(tmp_path / "cli",)) == base
    assert source_digest([tmp_path]) != source_digest([tmp_path], skip=(tmp_path / "cli",))
    (tmp_path / "mod.py").write_text("x = 2\n")
    assert source_digest([tmp_path], skip=(tmp_path / "cli",)) != base


def test_the_code_digest_reads_sources_not_docs_or_results(tmp_path):
    """The cache keys on the sources' bytes: an edited module changes the digest, a doc or a
    recorded entry does not (a resume after committing a run's entries used to recompute every
    cell, the commit being the key), and neither does the place the checkout lies in."""
    from roadside.provenance import source_digest

    def tree(root, module="x = 1\n", doc="# notes\n", entry="{}"):
        (root / "entries").mkdir(parents=True, exist_ok=True)
        (root / "mod.py").write_text(module)
        (root / "suite.json").write_text('{"instances": 3}')
        (root / "README.md").write_text(doc)
        (root / "entries" / "e.json").write_text(entry)
        return [root]

    base = source_digest(tree(tmp_path / "a"))
    assert source_digest(tree(tmp_path / "b")) == base  # another place, the same code
    assert source_digest(tree(tmp_path / "b", doc="# edited\n", entry='{"id": 1}')) == base
    assert source_digest(tree(tmp_path / "b", module="x = 2\n")) != base
    tree(tmp_path / "b")
    (tmp_path / "b" / "suite.json").write_text('{"instances": 4}')  # a suite's definition is code
    assert source_digest([tmp_path / "b"]) != base


@pytest.mark.parametrize("a_shape, b_shape", [((7, 3), (3, 2)), ((5, 4, 3), (3, 2)), ((4, 3, 3), (3, 6)),
                                              ((96, 96, 3), (3,)), ((3,), (3, 2))])
def test_exact_matmul_is_numpys_product_up_to_rounding(a_shape, b_shape):
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=a_shape), rng.normal(size=b_shape)
    ours = exact.matmul(a, b)
    assert ours.shape == (a @ b).shape
    np.testing.assert_allclose(ours, a @ b, rtol=1e-12, atol=1e-12)
    by_hand = sum(a[..., k, None] * b[k] for k in range(b.shape[0])) if b.ndim == 2 and a.ndim >= 2 else None
    if by_hand is not None:
        assert np.array_equal(ours, by_hand)  # in order k = 0, 1, ..., no fused multiply-add


def test_exact_inverse_norm_and_dot():
    rng = np.random.default_rng(1)
    m = rng.normal(size=(6, 3, 3)) + 3 * np.eye(3)
    np.testing.assert_allclose(exact.matmul(exact.inv3(m), m), np.broadcast_to(np.eye(3), m.shape), atol=1e-12)
    assert exact.norm([3.0, 4.0]) == 5.0 and exact.dot([1.0, 2.0], [3.0, 4.0]) == 11.0
    with pytest.raises(ValueError, match=r"shapes \(2, 3\) and \(2, 2\) do not align"):
        exact.matmul(np.ones((2, 3)), np.ones((2, 2)))
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        exact.inv3(np.zeros((3, 3)))


def test_the_environment_is_the_locked_one():
    """The libraries on the measured path are at the versions of ``requirements.lock`` (what
    ``scripts/setup.sh`` installs): a version change moves floats as a CPU does."""
    from importlib import metadata
    from pathlib import Path

    from roadside.provenance import LIBRARIES

    lock = {}
    for line in (Path(__file__).resolve().parents[1] / "requirements.lock").read_text().splitlines():
        if "==" in line and not line.startswith("#"):
            name, version = line.split("==", 1)
            lock[name.strip().lower()] = version.strip()
    for lib in LIBRARIES:
        assert lib in lock, f"{lib} is not pinned in requirements.lock"
        installed = metadata.version(lib).split("+")[0]
        assert installed == lock[lib], f"{lib} {installed} is installed; requirements.lock pins {lock[lib]}"
