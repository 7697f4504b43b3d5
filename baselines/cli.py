"""``roadside victims``: list the zoo; ``roadside victims eval NAME`` reproduces a test return."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("victims", help="list the shipped victim policies (or evaluate one)")
    p.set_defaults(handler=run_list)
    inner = p.add_subparsers(dest="victims_command", metavar="{eval}")
    e = inner.add_parser("eval", help="run a victim on the test seeds and print its return")
    e.add_argument("name", help="victim name (see `roadside victims`)")
    e.add_argument("--episodes", type=int, default=100,
                   help="episodes, on the test seeds 100000, 100001, ...")
    e.add_argument("--envs", type=int, default=10, help="envs run in lockstep (batched inference)")
    e.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    e.set_defaults(handler=run_eval)


def run_list(args: argparse.Namespace) -> int:
    from roadside.baselines.zoo import _read_index

    entries = _read_index()
    if not entries:
        print("the zoo is empty")
        return 0
    print(f"{'name':<22} {'family':<10} {'env':<24} {'test return ± std [95% CI]':<38} size")
    for e in entries.values():
        r = e.test_return
        ret = f"{r.mean:.1f} ± {r.std:.1f} [{r.ci95[0]:.1f}, {r.ci95[1]:.1f}] n={r.episodes}"
        print(f"{e.name:<22} {e.family:<10} {e.env_id:<24} {ret:<38} {e.size_bytes / 1e6:.1f} MB")
    return 0


def run_eval(args: argparse.Namespace) -> int:
    import time

    import torch

    from roadside.baselines.zoo import (
        TEST_SEEDS,
        evaluate_highway_victim,
        evaluate_victim,
        get_entry,
        load_victim,
        summarize,
    )

    torch.set_num_threads(args.threads)
    entry = get_entry(args.name)
    victim = load_victim(args.name)  # checksum verified here
    seeds = TEST_SEEDS[: args.episodes]
    t0 = time.time()
    if entry.family == "highway":  # each road from the seeded starts; finished = reached the end
        per_road = evaluate_highway_victim(victim, seeds=seeds, n_envs=args.envs, env_id=entry.env_id)
        for road, r in per_road.items():
            print(f"{args.name} on {road}: finished {sum(r['finished'])}/{len(r['finished'])}, "
                  f"mean return {sum(r['returns']) / len(r['returns']):.1f}")
        returns = [x for r in per_road.values() for x in r["returns"]]
    else:
        returns = evaluate_victim(victim, seeds=seeds, n_envs=args.envs, env_id=entry.env_id)
    s = summarize(returns, seeds)
    print(f"{args.name}: return {s.mean:.1f} ± {s.std:.1f} (std), "
          f"95% CI [{s.ci95[0]:.1f}, {s.ci95[1]:.1f}] over {s.episodes} episodes "
          f"(seeds {s.seeds[0]}-{s.seeds[1]}) in {time.time() - t0:.0f} s")
    ref = entry.test_return
    print(f"zoo index: {ref.mean:.1f} ± {ref.std:.1f}, "
          f"95% CI [{ref.ci95[0]:.1f}, {ref.ci95[1]:.1f}] over {ref.episodes} episodes")
    return 0
