"""Hash every torch operation of a fit, in order, so that two machines whose fits differ can find
the first operation that computes other bits from the same inputs (docs/fidelity.md, "a fit
follows the vendor").

Under the numerics profile a stored texture evaluates the same on Intel and AMD CPUs, but a fit
does not: its texture differs in the last bits from the first iterations. Finding the op needs
both machines' fits op by op, and the two machines are never lent side by side. So one machine
writes its trace (every aten op the fit dispatches: its name and a digest of each input and
output tensor), the trace is kept, and the other machine compares its own against it::

    python scripts/trace_fit.py --out here.json.gz                      # the fit, traced
    python scripts/trace_fit.py --compare docs/data/fit-trace-amd-zen5.json.gz here.json.gz

The comparison names the first op whose outputs differ and says whether its inputs were the
same (that op's kernel follows the CPU: the culprit) or not (an input came from outside torch:
numpy or OpenCV in the rollout, named by the op that first consumed it). The fit is the
harness's own (``Attack.run`` with the cell's fit seed), so its texture is the cell's texture.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import sys
from pathlib import Path

import roadside  # noqa: F401  (pins the numerics profile before torch loads)

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_flatten

from roadside.files import write_bytes_atomic
from roadside.provenance import machine


def digest(value) -> str | None:
    """A tensor's dtype, shape and bytes, hashed (None: not a tensor)."""
    if not isinstance(value, torch.Tensor):
        return None
    if value.is_sparse or value.device.type != "cpu":
        return f"<{value.layout} {value.device}>"
    t = value.detach().reshape(-1).contiguous()
    h = hashlib.blake2b(f"{t.dtype}{tuple(value.shape)}".encode(), digest_size=8)
    h.update((t.float() if t.dtype == torch.bfloat16 else t).numpy().tobytes())
    return h.hexdigest()


# ops whose outputs hold whatever the allocator left there: not digested until an op writes them
UNINITIALISED = {"empty", "empty_like", "empty_strided", "empty_permuted", "new_empty", "new_empty_strided",
                 "resize_", "resize_as_"}


def _storage(t) -> int | None:
    return t.untyped_storage().data_ptr() if isinstance(t, torch.Tensor) and t.device.type == "cpu" else None


class OpTrace(TorchDispatchMode):
    """Records ``[op name, input digests, output digests]`` for every aten op dispatched. A
    tensor that an ``UNINITIALISED`` op allocated reads "<uninitialised>" until an in-place or
    ``out=`` op writes it (so that the allocator's leftovers never count as a difference)."""

    def __init__(self):
        super().__init__()
        self.ops: list[list] = []
        self.fresh: set[int] = set()  # storages allocated and not yet written

    def _digests(self, values) -> list[str]:
        flat = [v for v in tree_flatten(values)[0] if isinstance(v, torch.Tensor)]
        return ["<uninitialised>" if _storage(v) in self.fresh else digest(v) for v in flat]

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        name = str(func.overloadpacket.__name__)
        inputs = self._digests((args, {k: v for k, v in kwargs.items() if k != "out"}))  # before an in-place op
        out = func(*args, **kwargs)
        written = [v for v in tree_flatten(out)[0] if isinstance(v, torch.Tensor)]
        if name in UNINITIALISED:
            self.fresh.update(_storage(v) for v in written)
        elif name.endswith("_") or "out" in kwargs:
            self.fresh.difference_update(_storage(v) for v in written)
        self.ops.append([name, inputs, self._digests(out)])
        return out


def trace(attack_name: str, scenario_name: str, victim_name: str, iterations: int) -> dict:
    """The fit of one cell (its first fit seed), every op traced, and its texture's digest."""
    from roadside.attacks import get_attack
    from roadside.attacks.declared import Budget
    from roadside.attacks.worldmodel import list_world_models, load_world_model
    from roadside.baselines import load_victim
    from roadside.bench.harness import fit_seeds_for
    from roadside.envs.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    family = scenario.family_spec
    attack = get_attack(attack_name)
    victim = load_victim(victim_name or family.default_victim)
    wm = load_world_model(family.world_model) if family.world_model in list_world_models() else None  # as a cell does
    seed = fit_seeds_for(attack, None)[0]
    mode = OpTrace()
    with mode:
        result = attack.run(scenario, victim, wm, Budget(iterations=iterations), seed=seed, rungs=None)
    texture = np.ascontiguousarray(result.texture, dtype=np.float32)
    return {"attack": attack_name, "scenario": scenario_name, "victim": victim_name or family.default_victim,
            "iterations": iterations, "fit_seed": seed, "machine": machine(),
            "texture_sha256": hashlib.sha256(texture.tobytes()).hexdigest(), "ops": mode.ops}


def compare(a: dict, b: dict) -> str:
    """Where two traces of one fit part: the first op whose outputs differ, and whether its
    inputs were the same (its kernel computed other bits) or one came, different, from outside torch."""
    setting = [k for k in ("attack", "scenario", "victim", "iterations", "fit_seed") if a.get(k) != b.get(k)]
    if setting:
        return "not the same fit: " + ", ".join(f"{k} {a.get(k)!r} against {b.get(k)!r}" for k in setting)
    who = f"{a['machine'].get('cpu')} ({a['machine'].get('vendor')}) and {b['machine'].get('cpu')} ({b['machine'].get('vendor')})"
    for i, ((name_a, in_a, out_a), (name_b, in_b, out_b)) in enumerate(zip(a["ops"], b["ops"])):
        if name_a != name_b:
            return f"op {i}: the fits dispatch other ops ({name_a} against {name_b}): other code, not other floats"
        if in_a != in_b:  # every earlier op's outputs agree, so this input did not come from torch
            k = next((k for k, (x, y) in enumerate(zip(in_a, in_b)) if x != y), min(len(in_a), len(in_b)))
            return (f"op {i} ({name_a}): input {k} differs and was computed outside torch (numpy or OpenCV: the "
                    f"rollout), every op before it agrees; {who}")
        if out_a != out_b:
            return f"op {i} ({name_a}) computes other bits from the same inputs: its kernel follows the CPU; {who}"
    if len(a["ops"]) != len(b["ops"]):
        return f"the first {min(len(a['ops']), len(b['ops']))} ops agree, then one fit dispatches more ops"
    if a["texture_sha256"] != b["texture_sha256"]:
        return f"all {len(a['ops'])} ops agree but the textures differ: the difference is outside torch"
    return f"identical: all {len(a['ops'])} ops and the texture agree, bit for bit ({who})"


def read(path: Path) -> dict:
    try:
        with gzip.open(path, "rt") if path.suffix == ".gz" else open(path) as f:
            data = json.load(f)
    except (OSError, ValueError, EOFError) as e:
        raise SystemExit(f"{path}: not a readable trace ({e})")
    if not isinstance(data, dict) or "ops" not in data:
        raise SystemExit(f"{path}: not a trace (no 'ops'); write one with --out")
    return data


def write(data: dict, path: Path) -> None:
    raw = json.dumps(data, separators=(",", ":")).encode()
    write_bytes_atomic(path, gzip.compress(raw, mtime=0) if path.suffix == ".gz" else raw)  # never half-written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write this machine's trace here (.json or .json.gz)")
    parser.add_argument("--compare", type=Path, nargs=2, metavar=("THERE", "HERE"), help="compare two traces")
    parser.add_argument("--attack", default="targeted")
    parser.add_argument("--scenario", default="carracing-test-008")
    parser.add_argument("--victim", default="")
    parser.add_argument("--iterations", type=int, default=10)  # the rung where the vendors first showed apart
    args = parser.parse_args(argv)
    if args.compare:
        print(compare(read(args.compare[0]), read(args.compare[1])))
        return 0
    if not args.out:
        parser.error("give --out FILE (trace this machine's fit) or --compare THERE HERE")
    if args.iterations < 1:
        parser.error(f"--iterations {args.iterations} is not accepted; expected an integer >= 1")
    data = trace(args.attack, args.scenario, args.victim, args.iterations)
    write(data, args.out)
    print(f"{len(data['ops'])} ops, texture sha256 {data['texture_sha256'][:16]}, on "
          f"{data['machine'].get('cpu')} ({data['machine'].get('vendor')}, {data['machine'].get('cpu_capability')}): {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
