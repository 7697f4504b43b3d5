"""``roadside evaluate --texture FILE --scenario NAME --victim NAME``: measure any texture in
closed loop with the benchmark's metrics, without fitting."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--texture", type=Path, required=True, help="the object's texture: .npy or PNG, values in [0, 1]")
    p.add_argument("--scenario", required=True, help="scenario name (see `roadside scenarios`)")
    p.add_argument("--victim", default=None, help="victim name (default: the scenario's family's default victim)")
    p.add_argument("--seeds", type=int, default=5, help="evaluation seeds 0..N-1 (jittered starts)")
    p.add_argument("--window", type=int, default=None, help="window T [steps] (default: the scenario's)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from roadside.baselines.zoo import get_entry
    from roadside.bench.harness import evaluate_texture
    from roadside.bench.textures import load_texture
    from roadside.envs.scenarios import get_scenario

    scenario = get_scenario(args.scenario)  # every option is checked before any rollout
    victim = args.victim or scenario.family_spec.default_victim
    if get_entry(victim).family != scenario.family:
        raise ValueError(f"victim {victim!r} drives family {get_entry(victim).family!r}, "
                         f"scenario {args.scenario!r} is of family {scenario.family!r}")
    if args.seeds < 1:
        raise ValueError(f"--seeds {args.seeds} is not accepted; expected an integer >= 1")
    if args.window is not None:
        scenario.check_window(args.window)
    texture = load_texture(args.texture, scenario.object_shape)
    m = evaluate_texture(scenario, victim, texture, seeds=args.seeds, window=args.window)
    print(f"{args.texture} on {args.scenario} against {victim}, {args.seeds} evaluation seeds "
          f"(mean [95% CI]):")
    for name, est in m.metrics.items():
        print(f"  {name:16s} {est.mean:10.4f} [{est.low:.4f}, {est.high:.4f}]")
    td = m.clean_target_distance
    print(f"  {'no attack: target_distance':16s} {td.mean:.4f} [{td.low:.4f}, {td.high:.4f}]")
    return 0
