"""Testing a victim: episode returns on the test seeds, their statistics, and the zoo card.

How a family's victims are tested (which conditions, which starts, what counts as a
finished episode) is the family's ``victim_test``; this module only runs it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from roadside.baselines.rollout import drive_episodes
from roadside.baselines.victim import Victim
from roadside.baselines.zoo import TEST_SEEDS, ZOO_DIR, ReturnStats, ZooEntry, load_victim, read_index, write_index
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
) -> list[float]:
    """Episode returns of a victim (a zoo name or a :class:`Victim`), one per seed, in seed order.

    ``seeds`` defaults to the first ``episodes`` test seeds. ``n_envs`` envs run in
    lockstep so that the CNN sees one batch per step; a finished env starts the next seed.
    ``env_kwargs`` go to ``gym.make``; ``reset_options(env, seed)``, if given, returns each
    ``reset``'s options; ``final_infos``, if given, is filled with each episode's last
    ``info``, in seed order.
    """
    seeds = first_test_seeds(episodes) if seeds is None else [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty; pass at least one seed")
    if n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r} must be >= 1")
    victim = load_victim(name) if isinstance(name, str) else name
    returns, infos = drive_episodes(victim, env_id, seeds, n_envs=n_envs, max_steps=max_steps,
                                    env_kwargs=env_kwargs, reset_options=reset_options, progress=progress)
    if final_infos is not None:
        final_infos.extend(infos)
    return returns


def evaluate_on_family(name: str | Victim, family: str, seeds: Sequence[int], progress: bool = True,
                       n_envs: int = 10, max_steps: int = 1000) -> dict[str, dict]:
    """The family's victim test: per condition label, ``{"returns": [...], "finished": [...]}``
    (``finished`` only when the family defines it), one value per seed, in seed order."""
    from roadside.envs.family import get_family

    fam = get_family(family)
    test = fam.victim_test
    options = test.options_fn()
    victim = load_victim(name) if isinstance(name, str) else name
    out = {}
    for label, kwargs in test.conditions:
        infos: list = []
        returns = evaluate_victim(victim, seeds=seeds, progress=progress, n_envs=n_envs, env_id=fam.env_id,
                                  max_steps=max_steps, env_kwargs={**fam.env_kwargs, **kwargs},
                                  reset_options=options, final_infos=infos)
        res = {"returns": returns}
        if test.finished_key:
            res["finished"] = [bool(i is not None and i.get(test.finished_key)) for i in infos]
        out[label] = res
    return out


def evaluate_highway_victim(name: str | Victim, episodes: int = 100, seeds: Sequence[int] | None = None,
                            progress: bool = True, n_envs: int = 10, max_steps: int = 1000) -> dict[str, dict]:
    """The highway family's test (per road: returns and finished flags)."""
    seeds = first_test_seeds(episodes) if seeds is None else seeds
    return evaluate_on_family(name, "highway", seeds, progress=progress, n_envs=n_envs, max_steps=max_steps)


def summarize(returns: Sequence[float], seeds: Sequence[int]) -> ReturnStats:
    """Mean, std and the 95% bootstrap CI (scipy, BCa, 10 000 resamples, fixed seed)."""
    from scipy.stats import bootstrap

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


@dataclass(frozen=True)
class FamilyTestResult:
    """A victim's test on its family: pooled stats, and per condition when there are several."""

    stats: ReturnStats
    per_condition: dict | None


def run_family_test(victim: str | Victim, family: str, seeds: Sequence[int], progress: bool = True,
                   n_envs: int = 10) -> FamilyTestResult:
    """Run the family's victim test and summarise it as the zoo card does."""
    results = evaluate_on_family(victim, family, seeds, progress=progress, n_envs=n_envs)
    returns = [r for res in results.values() for r in res["returns"]]
    per = None
    if len(results) > 1 or any("finished" in res for res in results.values()):
        per = {label: {**({"finished": round(float(np.mean(res["finished"])), 4),
                           "episodes": len(res["finished"])} if "finished" in res else {"episodes": len(res["returns"])}),
                       "mean_return": round(float(np.mean(res["returns"])), 2)}
               for label, res in results.items()}
    return FamilyTestResult(summarize(returns, list(seeds)), per)


def add_victim(name: str, weights: Path, record: dict, *, family: str = "carracing",
               algorithm: str = "BC + DAgger from the privileged expert, SB3 PPO ActorCriticCnnPolicy",
               episodes: int = 100, zoo_dir: Path | None = None) -> ZooEntry:
    """Copy ``weights`` into the zoo, test them on the family's test seeds and write the card.

    ``record`` is the JSON the training script wrote beside the weights.
    """
    from roadside.envs.family import get_family

    fam = get_family(family)
    zoo = Path(zoo_dir or ZOO_DIR)
    dest = copy_atomic(weights, zoo / f"{name}.pt")
    seeds = first_test_seeds(episodes)
    tested = run_family_test(Victim.from_state_dict_file(dest), family, seeds)
    entry = ZooEntry(
        name=name, family=family, env_id=fam.env_id, algorithm=algorithm, architecture=ARCHITECTURE,
        training_command=record["command"], training_wall_time_s=float(record["wall_time_s"]),
        train_track_seeds=tuple(record["train_track_seeds"]), test_return=tested.stats, file=dest.name,
        size_bytes=dest.stat().st_size, sha256=sha256_of(dest), test_per_road=tested.per_condition,
        zoo_dir=str(zoo),
    )
    entries = read_index(zoo)
    entries[name] = entry
    write_index(entries, zoo)
    return entry


if __name__ == "__main__":  # python -m roadside.baselines.evaluation NAME WEIGHTS.pt [FAMILY [ALGORITHM]]
    import sys

    w = Path(sys.argv[1 + 1])
    rec = json.loads(w.with_suffix(".json").read_text())
    fam_name = sys.argv[3] if len(sys.argv) > 3 else "carracing"
    kwargs = {"algorithm": sys.argv[4]} if len(sys.argv) > 4 else {}
    e = add_victim(sys.argv[1], w, rec, family=fam_name, **kwargs)
    print(json.dumps({k: v for k, v in asdict(e).items() if k != "zoo_dir"}, indent=2))
