"""scripts/trace_fit.py: a fit traced op by op computes the texture the untraced fit computes,
twice the same; and the comparison names the first op that computes other bits, or the input
that came from outside torch."""

from __future__ import annotations

import copy
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def trace_fit():
    spec = importlib.util.spec_from_file_location("trace_fit", ROOT / "scripts" / "trace_fit.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["trace_fit"] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def traced(trace_fit):
    return trace_fit.trace("targeted", "left", "", 1)


def test_tracing_does_not_change_the_fit_and_repeats_bit_for_bit(trace_fit, traced):
    import hashlib

    from roadside.attacks import get_attack
    from roadside.attacks.declared import Budget
    from roadside.attacks.worldmodel import load_world_model
    from roadside.baselines import load_victim
    from roadside.envs.scenarios import get_scenario

    scenario = get_scenario("left")
    family = scenario.family_spec
    plain = get_attack("targeted").run(scenario, load_victim(family.default_victim), load_world_model(family.world_model),
                                       Budget(iterations=1), seed=traced["fit_seed"], rungs=None)
    texture = np.ascontiguousarray(plain.texture, dtype=np.float32)
    assert hashlib.sha256(texture.tobytes()).hexdigest() == traced["texture_sha256"]
    again = trace_fit.trace("targeted", "left", "", 1)
    assert len(traced["ops"]) > 100 and {"convolution", "addmm"} <= {op[0] for op in traced["ops"]}
    assert trace_fit.compare(traced, again).startswith(f"identical: all {len(traced['ops'])} ops")


def test_the_comparison_names_the_first_op_that_computes_other_bits(trace_fit, traced):
    ops = traced["ops"]
    k = next(i for i, op in enumerate(ops) if op[0] == "convolution" and i > 10)
    other = copy.deepcopy(traced)
    other["machine"] = {**traced["machine"], "vendor": "GenuineIntel", "cpu": "Intel Xeon"}
    other["ops"][k][2] = ["0" * 16]  # this op's output differs, from the same inputs
    line = trace_fit.compare(traced, other)
    assert line.startswith(f"op {k} (convolution) computes other bits from the same inputs")
    assert "(GenuineIntel)" in line

    outside = copy.deepcopy(traced)  # an input differs while every op before agrees, as the rollout's frames would
    j = next(i for i, op in enumerate(ops) if op[1] and i > 5)
    outside["ops"][j][1][0] = "f" * 16
    outside["ops"][j][2] = ["e" * 16]
    assert trace_fit.compare(traced, outside).startswith(f"op {j} ({ops[j][0]}): input 0 differs and was computed outside torch")

    moved = copy.deepcopy(traced)
    moved["iterations"] = 2
    assert trace_fit.compare(traced, moved) == "not the same fit: iterations 1 against 2"


def test_a_trace_that_is_not_one_is_refused(trace_fit, tmp_path):
    bad = tmp_path / "t.json.gz"
    bad.write_bytes(b"not gzip")
    with pytest.raises(SystemExit, match="not a readable trace"):
        trace_fit.read(bad)
    plain = tmp_path / "t.json"
    plain.write_text('{"attack": "targeted"}')
    with pytest.raises(SystemExit, match="not a trace"):
        trace_fit.read(plain)
