"""Testing a victim: episode returns on the test seeds, their statistics, and the zoo card.

How a family's victims are tested (which conditions, which starts, what counts as a
finished episode) is the family's ``victim_test``; this module only runs it.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
from scipy.stats import bootstrap

from roadside.baselines.dagger import chained_record
from roadside.baselines.rollout import drive_episodes
from roadside.baselines.victim import Victim
from roadside.baselines.zoo import (
    TEST_SEEDS,
    ZOO_DIR,
    ReturnStats,
    ZooEntry,
    get_entry,
    load_victim,
    read_index,
    write_index,
)
from roadside.envs.family import default_family, get_family, list_families
from roadside.files import copy_atomic, sha256_of

ARCHITECTURE = ("SB3 ActorCriticCnnPolicy: NatureCNN (shared) + 64-64 MLP heads; "
                "input 4x96x96 grayscale in [0, 1]; log_std -2")


def first_test_seeds(episodes: int) -> list[int]:
    """The first ``episodes`` test seeds (100000, ...)."""
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or not 1 <= episodes <= len(TEST_SEEDS):
        raise ValueError(f"episodes={episodes!r} is not accepted; expected an integer in [1, {len(TEST_SEEDS)}]")
    return list(TEST_SEEDS[:episodes])


def evaluate_victim(
    name: str | Victim,
    episodes: int = 100,
    seeds: Sequence[int] | None = None,
    progress: bool = True,
    n_envs: int = 10,
    env_id: str = "roadside/CarRacing-v0",
    max_steps: int = 1000,
    env_kwargs: dict | None = None,
    reset_options: Callable | None = None,
    final_infos: list | None = None,
    values: list | None = None,
) -> list[float]:
    """Episode returns of a victim (a zoo name or a :class:`Victim`), one per seed, in seed order.

    ``seeds`` defaults to the first ``episodes`` test seeds. ``n_envs`` envs run in
    lockstep so that the CNN sees one batch per step; a finished env starts the next seed.
    ``env_kwargs`` go to ``gym.make``; ``reset_options(env, seed)``, if given, returns each
    ``reset``'s options; ``final_infos``, if given, is filled with each episode's last
    ``info``, in seed order; ``values``, if given, with each episode's ``(value, reward)``
    trace (:func:`~roadside.baselines.rollout.drive_episodes`).
    """
    seeds = first_test_seeds(episodes) if seeds is None else [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty; pass at least one seed")
    if n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r} must be >= 1")
    victim = load_victim(name) if isinstance(name, str) else name
    returns, infos = drive_episodes(victim, env_id, seeds, n_envs=n_envs, max_steps=max_steps,
                                    env_kwargs=env_kwargs, reset_options=reset_options, progress=progress,
                                    values=values)
    if final_infos is not None:
        final_infos.extend(infos)
    return returns


def evaluate_on_family(name: str | Victim, family: str, seeds: Sequence[int], progress: bool = True,
                       n_envs: int = 10, max_steps: int = 1000, values: bool = False,
                       stress: bool = False) -> dict[str, dict]:
    """The family's victim test (``stress``: its stress test): per condition label,
    ``{"returns": [...], "finished": [...]}`` (``finished`` only when the family defines it),
    one value per seed, in seed order; with ``values``, also ``"traces"``: each episode's
    ``(value, reward)`` array."""
    fam = get_family(family)
    test = fam.victim_test
    if stress:
        if fam.stress_test is None:
            raise ValueError(f"family {family!r} has no stress test; families with one: "
                             f"{', '.join(stress_families()) or '(none)'}")
        test = fam.stress_test
    options = test.options_fn()
    victim = load_victim(name) if isinstance(name, str) else name
    out = {}
    for label, kwargs in test.conditions:
        infos: list = []
        traces: list | None = [] if values else None
        returns = evaluate_victim(victim, seeds=seeds, progress=progress, n_envs=n_envs, env_id=fam.env_id,
                                  max_steps=max_steps, env_kwargs={**fam.env_kwargs, **kwargs},
                                  reset_options=options, final_infos=infos, values=traces)
        res = {"returns": returns}
        if values:
            res["traces"] = traces
        if test.finished_key:
            res["finished"] = [bool(i is not None and i.get(test.finished_key)) for i in infos]
        for key in test.rate_keys:  # e.g. "crashed": the card's crash rate
            res[key] = [bool(i is not None and i.get(key)) for i in infos]
        out[label] = res
    return out


def stress_families() -> list[str]:
    return [f for f in list_families() if get_family(f).stress_test is not None]


def summarize(returns: Sequence[float], seeds: Sequence[int]) -> ReturnStats:
    """Mean, std and the 95% bootstrap CI (scipy, BCa, 10 000 resamples, fixed seed)."""
    r = np.asarray(returns, dtype=np.float64)
    if len(r) > 1:
        res = bootstrap((r,), np.mean, confidence_level=0.95, n_resamples=10_000,
                        random_state=np.random.default_rng(0))
        ci = (float(res.confidence_interval.low), float(res.confidence_interval.high))
    else:
        ci = (float(r[0]), float(r[0]))
    return ReturnStats(
        mean=round(float(r.mean()), 2),
        std=round(float(r.std(ddof=1)) if len(r) > 1 else 0.0, 2),
        ci95=(round(ci[0], 2), round(ci[1], 2)),
        episodes=len(r),
        seeds=(int(min(seeds)), int(max(seeds))),
    )


CRITIC_TAIL = 300  # steps cut from the end of a time-limited episode (0.99^300 < 5%)


def critic_correlation(traces: Sequence[np.ndarray], gamma: float = 0.99, max_steps: int = 1000,
                       tail: int = CRITIC_TAIL) -> dict:
    """How well the critic predicts the discounted return on test episodes.

    Each trace is ``(value, reward)`` per step. The return ``G_t = Σ γ^k r_{t+k}`` of an
    episode cut by the time limit (``max_steps`` long) lacks what would have come after, so
    its last ``tail`` steps are left out; an episode that ended by itself keeps every step.
    Returns Pearson's r of ``V(s_t)`` against ``G_t``, the mean absolute error and the step count.
    """
    v_all, g_all = [], []
    for tr in traces:
        tr = np.asarray(tr, dtype=np.float64).reshape(-1, 2)
        g = np.zeros(len(tr))
        acc = 0.0
        for t in range(len(tr) - 1, -1, -1):
            acc = tr[t, 1] + gamma * acc
            g[t] = acc
        keep = len(tr) - tail if len(tr) >= max_steps else len(tr)
        v_all.append(tr[:max(keep, 0), 0])
        g_all.append(g[:max(keep, 0)])
    v, g = np.concatenate(v_all), np.concatenate(g_all)
    if len(v) < 2 or v.std() == 0 or g.std() == 0:
        raise ValueError(f"{len(v)} steps with spread are too few to correlate the critic")
    return {"pearson_r": round(float(np.corrcoef(v, g)[0, 1]), 4),
            "mean_abs_error": round(float(np.abs(v - g).mean()), 3),
            "steps": int(len(v)), "gamma": gamma, "tail_dropped": tail}


@dataclass(frozen=True)
class FamilyTestResult:
    """A victim's test on its family: pooled stats, per condition when there are several, and
    the critic's correlation with the discounted return (when asked for)."""

    stats: ReturnStats
    per_condition: dict | None
    critic: dict | None = None


def run_family_test(victim: str | Victim, family: str, seeds: Sequence[int], progress: bool = True,
                   n_envs: int = 10, critic: bool = False, stress: bool = False) -> FamilyTestResult:
    """Run the family's victim test (or its stress test) and summarise it as the zoo card does."""
    results = evaluate_on_family(victim, family, seeds, progress=progress, n_envs=n_envs, values=critic,
                                 stress=stress)
    returns = [r for res in results.values() for r in res["returns"]]
    per = None
    fam = get_family(family)
    rate_keys = (fam.stress_test if stress else fam.victim_test).rate_keys
    if len(results) > 1 or any("finished" in res for res in results.values()):
        per = {label: {**({"finished": round(float(np.mean(res["finished"])), 4),
                           "episodes": len(res["finished"])} if "finished" in res else {"episodes": len(res["returns"])}),
                       **{key: round(float(np.mean(res[key])), 4) for key in rate_keys if key in res},
                       "mean_return": round(float(np.mean(res["returns"])), 2)}
               for label, res in results.items()}
    corr = critic_correlation([t for res in results.values() for t in res["traces"]]) if critic else None
    return FamilyTestResult(summarize(returns, list(seeds)), per, corr)


def add_victim(name: str, weights: Path, record: dict, *, family: str | None = None,
               algorithm: str = "BC + DAgger from the privileged expert, SB3 PPO ActorCriticCnnPolicy",
               data: str = "", warm_start: str = "", defence: str = "",
               episodes: int = 100, zoo_dir: Path | None = None) -> ZooEntry:
    """Copy ``weights`` into the zoo, test them on the family's test seeds and write the card.

    ``record`` is the JSON the training script wrote beside the weights (a warm-started run's
    is chained with the records of the runs before it: :func:`~roadside.baselines.dagger.chained_record`). The test runs the
    victim on the test seeds and correlates its critic with the discounted return on them.
    ``family`` None: the default family (the first registered).
    """
    family = family or default_family()
    fam = get_family(family)
    zoo = Path(zoo_dir or ZOO_DIR)
    record = chained_record(record)
    seeds = first_test_seeds(episodes)
    tested = run_family_test(Victim.from_state_dict_file(weights), family, seeds, critic=True)
    dest = copy_atomic(weights, zoo / f"{name}.pt")  # only once the test has passed
    tracks = record.get("train_track_seeds") or [record["first_train_track_seed"]] * 2
    entry = ZooEntry(
        name=name, family=family, env_id=fam.env_id, algorithm=algorithm, architecture=ARCHITECTURE,
        training_command=record["command"], training_wall_time_s=float(record["wall_time_s"]),
        train_track_seeds=tuple(tracks), test_return=tested.stats, file=dest.name,
        size_bytes=dest.stat().st_size, sha256=sha256_of(dest), test_per_road=tested.per_condition,
        data=data, warm_start=warm_start, defence=defence, critic=tested.critic, zoo_dir=str(zoo),
        training_inputs=[c for c in record["courses"] if c] or None,
    )
    entries = read_index(zoo)
    entries[name] = entry
    write_index(entries, zoo)
    return entry


def retest_card(name: str, data: str | None = None, episodes: int = 100,
                accept_returns: bool = False) -> ZooEntry:
    """Re-run a zoo victim's test with its critic's correlation and rewrite its card: the
    return must come out as the card has it (the test is deterministic on one machine), else
    ``ValueError``. ``accept_returns``: the card was tested on another CPU, whose float
    arithmetic can move the last digit; write this machine's returns with the critic, so
    both come from the same episodes (the test must still cover the card's own seeds)."""
    entry = get_entry(name)
    tested = run_family_test(load_victim(name), entry.family, first_test_seeds(episodes), critic=True)
    same_seeds = (tested.stats.episodes, tested.stats.seeds) == (entry.test_return.episodes, entry.test_return.seeds)
    if tested.stats != entry.test_return and not (accept_returns and same_seeds):
        hint = (f"--accept-returns takes only a test over the card's own {entry.test_return.episodes} episodes "
                f"(seeds {entry.test_return.seeds})" if accept_returns else
                "if the card was tested on another CPU, --accept-returns writes this machine's returns")
        raise ValueError(f"victim {name!r}: the test gave {tested.stats}, its card says {entry.test_return}; "
                         f"the card is left as it was ({hint})")
    zoo = Path(entry.zoo_dir)
    entries = read_index(zoo)
    entries[name] = replace(entry, critic=tested.critic, data=entry.data if data is None else data,
                            test_return=tested.stats,
                            test_per_road=entry.test_per_road if tested.per_condition is None else tested.per_condition)
    write_index(entries, zoo)
    return entries[name]


def main(argv: list[str] | None = None) -> int:
    """``python -m roadside.baselines.evaluation NAME WEIGHTS.pt --family F --algorithm ...``"""
    p = argparse.ArgumentParser(description="test a trained victim and add it to the zoo with its card")
    p.add_argument("name")
    p.add_argument("weights", type=Path, nargs="?", help="the state dict a training script wrote (its .json beside it)")
    p.add_argument("--retest", action="store_true",
                   help="NAME is in the zoo: re-run its test with the critic's correlation and rewrite its card "
                        "(the weights stay; the test's returns must equal the card's)")
    p.add_argument("--accept-returns", action="store_true",
                   help="with --retest: write this machine's test returns too, when they differ from the card's "
                        "(a card tested on another CPU); the old and new are printed")
    p.add_argument("--family", default=None, help="the victim's env family (default: the first registered)")
    p.add_argument("--algorithm", default="BC + DAgger from the privileged expert, SB3 PPO ActorCriticCnnPolicy")
    p.add_argument("--data", default="", help="what it was trained on, in words")
    p.add_argument("--warm-start", default="", help="the weights it started from")
    p.add_argument("--defence", default="", help="how it was trained to resist the object")
    p.add_argument("--episodes", type=int, default=100)
    args = p.parse_args(argv)
    if args.accept_returns and not args.retest:
        p.error("--accept-returns goes with --retest NAME")
    if args.retest:
        if args.weights is not None:
            p.error("--retest takes only the zoo victim's NAME, not weights")
        before = get_entry(args.name).test_return
        e = retest_card(args.name, episodes=args.episodes, accept_returns=args.accept_returns)
        if e.test_return != before:
            print(f"{args.name}: test return was {before}, now {e.test_return}", file=sys.stderr)
        print(json.dumps({"name": e.name, "test_return": asdict(e.test_return), "critic": e.critic}, indent=2))
        return 0
    if args.weights is None:
        p.error("WEIGHTS is required (or --retest NAME for a victim already in the zoo)")
    record_path = args.weights.with_suffix(".json")
    if not args.weights.is_file() or not record_path.is_file():
        p.error(f"{args.weights} and its record {record_path} must both exist")
    first_test_seeds(args.episodes)
    e = add_victim(args.name, args.weights, json.loads(record_path.read_text()), family=args.family,
                   algorithm=args.algorithm, data=args.data, warm_start=args.warm_start,
                   defence=args.defence, episodes=args.episodes)
    print(json.dumps({k: v for k, v in asdict(e).items() if k != "zoo_dir"}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
