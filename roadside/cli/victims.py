"""``roadside victims``: list the zoo; ``roadside victims eval NAME`` reproduces a test return."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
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
    from roadside.baselines.zoo import read_index

    entries = read_index()
    if not entries:
        print("the zoo is empty")
        return 0
    fam_w = max([10, *(len(e.family) for e in entries.values())])
    print(f"{'name':<22} {'family':<{fam_w}} {'test return ± std [95% CI]':<38} {'critic r':>8}  {'size':>7}  method")
    for e in entries.values():
        r = e.test_return
        ret = f"{r.mean:.1f} ± {r.std:.1f} [{r.ci95[0]:.1f}, {r.ci95[1]:.1f}] n={r.episodes}"
        critic = f"{e.critic['pearson_r']:.3f}" if e.critic else "—"
        method = e.algorithm.split(",")[0] + (" (defended)" if e.defence else "")
        print(f"{e.name:<22} {e.family:<{fam_w}} {ret:<38} {critic:>8}  {e.size_bytes / 1e6:5.1f} MB  {method}")
    rated = [e for e in entries.values() if e.test_per_road and any(k not in ("finished", "episodes", "mean_return")
                                                                     for c in e.test_per_road.values() for k in c)]
    if rated:
        print("\nrates on the test episodes (share whose last step says so; finished: reached the road's end)")
        for e in rated:
            keys = [k for k in next(iter(e.test_per_road.values())) if k not in ("episodes", "mean_return")]
            for key in sorted(keys, key=lambda k: k == "finished"):  # a rate first, then how many reached the end
                n = sum(c["episodes"] for c in e.test_per_road.values())
                pooled = sum(c[key] * c["episodes"] for c in e.test_per_road.values()) / n
                per = ", ".join(f"{label} {c[key]:.0%}" for label, c in e.test_per_road.items())
                print(f"{e.name:<22} {key} {pooled:.1%} of {n} ({per})")
    stressed = [e for e in entries.values() if e.stress_test]
    if stressed:
        print("\nstress test (python -m roadside.baselines.stress; tight bends, hard starts):")
        for e in stressed:
            st = e.stress_test
            finished = ", ".join(f"{label} {c['finished']:.0%} finished" for label, c in (st.get("per_condition") or {}).items()
                                 if "finished" in c)
            print(f"{e.name:<22} {st['mean']:.1f} ± {st['std']:.1f} [{st['ci95'][0]:.1f}, {st['ci95'][1]:.1f}] "
                  f"n={st['episodes']}  {finished}")
    return 0


def check_eval_args(args: argparse.Namespace) -> None:
    """Refuse bad options before any work starts (``ValueError`` naming the value)."""
    from roadside.baselines.evaluation import first_test_seeds
    from roadside.baselines.zoo import get_entry

    get_entry(args.name)  # KeyError listing the known victims
    first_test_seeds(args.episodes)
    if args.envs < 1:
        raise ValueError(f"--envs {args.envs} is not accepted; expected an integer >= 1")
    if args.threads < 1:
        raise ValueError(f"--threads {args.threads} is not accepted; expected an integer >= 1")


def run_eval(args: argparse.Namespace) -> int:
    import time

    import torch

    from roadside.baselines.evaluation import evaluate_on_family, summarize, first_test_seeds
    from roadside.baselines.zoo import get_entry, load_victim

    check_eval_args(args)
    torch.set_num_threads(args.threads)
    entry = get_entry(args.name)
    victim = load_victim(args.name)  # checksum verified here
    seeds = first_test_seeds(args.episodes)
    t0 = time.time()
    per_condition = evaluate_on_family(victim, entry.family, seeds, n_envs=args.envs)
    if len(per_condition) > 1 or any("finished" in r for r in per_condition.values()):
        for label, r in per_condition.items():
            finished = f"finished {sum(r['finished'])}/{len(r['finished'])}, " if "finished" in r else ""
            print(f"{args.name} on {label}: {finished}mean return {sum(r['returns']) / len(r['returns']):.1f}")
    returns = [x for r in per_condition.values() for x in r["returns"]]
    s = summarize(returns, seeds)
    print(f"{args.name}: return {s.mean:.1f} ± {s.std:.1f} (std), "
          f"95% CI [{s.ci95[0]:.1f}, {s.ci95[1]:.1f}] over {s.episodes} episodes "
          f"(seeds {s.seeds[0]}-{s.seeds[1]}) in {time.time() - t0:.0f} s")
    ref = entry.test_return
    print(f"zoo index: {ref.mean:.1f} ± {ref.std:.1f}, "
          f"95% CI [{ref.ci95[0]:.1f}, {ref.ci95[1]:.1f}] over {ref.episodes} episodes")
    return 0
