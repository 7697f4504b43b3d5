"""The victim zoo: shipped policy weights, their index, and the test that reproduces them.

``baselines/zoo/index.json`` holds one entry per victim — name, env family and id, the
algorithm, the command that trained it, its return on the test seeds (mean, std, 95%
bootstrap CI) and its weight file's name, size and sha256. The checksum is checked
before a byte of the file reaches ``torch.load``; the load itself is ``weights_only``.

The test seeds are 100000-100099: never seen in training (the training script drives
tracks 0, 1, 2, ...).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from roadside.baselines.victim import Victim

ZOO_DIR = Path(__file__).resolve().parent / "zoo"
INDEX_NAME = "index.json"
TEST_SEEDS = tuple(range(100000, 100100))

# HighwayRoad victims are tested on every road, from a start drawn from each test seed.
HIGHWAY_ROADS = ("straight", "left", "right")
HIGHWAY_START_S = 5.0  # [m] along the road, as the env's default start
HIGHWAY_MAX_LATERAL = 1.0  # [m] |offset| from the centre-lane centre (the car stays in the lane)
HIGHWAY_MAX_HEADING = 0.05  # [rad] |heading error| relative to the road
HIGHWAY_SPEED_RANGE = (10.0, 25.0)  # [m/s] start speed


def highway_start_options(env, seed: int) -> dict:
    """The ``reset`` options of a HighwayRoad episode with seed ``seed``: a start
    ``HIGHWAY_START_S`` m along the centre lane, lateral offset, heading error and speed drawn
    uniformly from ``numpy.random.default_rng(seed)`` (the same draw on every road)."""
    import math

    base = env.unwrapped
    rng = np.random.default_rng(int(seed))
    lateral = float(rng.uniform(-HIGHWAY_MAX_LATERAL, HIGHWAY_MAX_LATERAL))
    dheading = float(rng.uniform(-HIGHWAY_MAX_HEADING, HIGHWAY_MAX_HEADING))
    speed = float(rng.uniform(*HIGHWAY_SPEED_RANGE))
    lane = base.network.get_lane(("a", "b", 1))
    x, y = lane.position(HIGHWAY_START_S, lateral)
    angle = float(lane.heading_at(HIGHWAY_START_S)) + dheading - math.pi / 2
    return {"start_pose": (float(x), float(y), angle), "start_speed": speed}


@dataclass(frozen=True)
class ReturnStats:
    """Episode returns summarised: mean, std (ddof 1), 95% bootstrap CI of the mean."""

    mean: float
    std: float
    ci95: tuple[float, float]
    episodes: int
    seeds: tuple[int, int]  # first and last seed


@dataclass(frozen=True)
class ZooEntry:
    """One shipped victim."""

    name: str
    family: str  # env family: "carracing" | "highway"
    env_id: str
    algorithm: str
    architecture: str
    training_command: str
    training_wall_time_s: float
    train_track_seeds: tuple[int, int]
    test_return: ReturnStats
    file: str
    size_bytes: int
    sha256: str
    # highway only: per road, {"finished": fraction of test episodes that reached the road
    # end, "episodes": n, "mean_return": m}; test_return then pools every road's episodes.
    test_per_road: dict | None = None

    @classmethod
    def from_json(cls, d: dict) -> ZooEntry:
        d = dict(d)
        tr = dict(d["test_return"])
        tr["ci95"], tr["seeds"] = tuple(tr["ci95"]), tuple(tr["seeds"])
        d["test_return"] = ReturnStats(**tr)
        d["train_track_seeds"] = tuple(d["train_track_seeds"])
        return cls(**d)


# --------------------------------------------------------------------------- index
def _read_index(zoo_dir: Path | None = None) -> dict[str, ZooEntry]:
    path = Path(zoo_dir or ZOO_DIR) / INDEX_NAME
    if not path.is_file():
        return {}
    raw = json.loads(path.read_text())
    return {e["name"]: ZooEntry.from_json(e) for e in raw["victims"]}


def _write_index(entries: dict[str, ZooEntry], zoo_dir: Path | None = None) -> None:
    path = Path(zoo_dir or ZOO_DIR) / INDEX_NAME
    victims = [{k: v for k, v in asdict(entries[name]).items()
                if not (k == "test_per_road" and v is None)} for name in sorted(entries)]
    body = {"version": 1, "victims": victims}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(body, indent=2) + "\n")
    os.replace(tmp, path)


def list_victims(zoo_dir: Path | None = None) -> list[str]:
    """Names of the shipped victims, sorted."""
    return sorted(_read_index(zoo_dir))


def get_entry(name: str, zoo_dir: Path | None = None) -> ZooEntry:
    """The index entry of ``name``; ``KeyError`` listing the known names otherwise."""
    entries = _read_index(zoo_dir)
    if name not in entries:
        known = ", ".join(sorted(entries)) or "(none)"
        raise KeyError(f"unknown victim {name!r}; known victims: {known}")
    return entries[name]


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_victim(name: str, zoo_dir: Path | None = None) -> Victim:
    """The victim ``name`` as a :class:`Victim` in eval mode, after checking its sha256.

    Raises ``KeyError`` for an unknown name and ``ValueError`` (message containing
    "checksum" and the file's path) when the file is missing or differs from the index.
    """
    entry = get_entry(name, zoo_dir)
    path = Path(zoo_dir or ZOO_DIR) / entry.file
    if not path.is_file():
        raise ValueError(
            f"checksum check failed for victim {name!r}: weight file {path} is missing"
        )
    digest = sha256_of(path)
    if digest != entry.sha256:
        raise ValueError(
            f"checksum mismatch for victim {name!r}: {path} has sha256 {digest}, "
            f"the zoo index expects {entry.sha256}"
        )
    return Victim.from_state_dict_file(path)


# --------------------------------------------------------------------------- evaluation
def evaluate_victim(
    name: str | Victim,
    episodes: int = 100,
    seeds: Sequence[int] | None = None,
    progress: bool = True,
    n_envs: int = 10,
    env_id: str = "roadside/CarRacing-v0",
    max_steps: int = 1000,
    env_kwargs: dict | None = None,
    reset_options=None,
    final_infos: list | None = None,
) -> list[float]:
    """Episode returns of a victim (a zoo name or a :class:`Victim`), one per seed, in seed order.

    ``seeds`` defaults to the first ``episodes`` test seeds (100000, ...). ``n_envs`` envs
    run in lockstep so that the CNN sees one batch per step; a finished env starts the
    next seed.

    ``env_kwargs`` go to ``gym.make`` (e.g. ``{"road": "left"}``); ``reset_options(env, seed)``,
    if given, returns the ``options`` of each ``reset`` (see :func:`highway_start_options`);
    ``final_infos``, if given, is filled with each episode's last ``info``, in seed order.
    """
    import gymnasium as gym
    import torch
    from tqdm import tqdm

    import roadside  # noqa: F401
    from roadside.baselines.observation import VictimObservation

    if seeds is None:
        if not 1 <= episodes <= len(TEST_SEEDS):
            raise ValueError(
                f"episodes={episodes!r} must be in [1, {len(TEST_SEEDS)}] (or pass seeds)"
            )
        seeds = TEST_SEEDS[:episodes]
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds is empty; pass at least one seed")
    if n_envs < 1:
        raise ValueError(f"n_envs={n_envs!r} must be >= 1")
    victim = load_victim(name) if isinstance(name, str) else name
    victim.eval()
    envs = [
        VictimObservation(gym.make(env_id, max_episode_steps=max_steps, **(env_kwargs or {})))
        for _ in range(min(n_envs, len(seeds)))
    ]
    queue = list(enumerate(seeds))
    returns = [0.0] * len(seeds)
    last_infos: list[dict | None] = [None] * len(seeds)

    def options(env, seed):
        return None if reset_options is None else reset_options(env, seed)
    slots: list[tuple[int, np.ndarray] | None] = []  # (episode index, current stack)
    for env in envs:
        i, seed = queue.pop(0)
        obs, _ = env.reset(seed=seed, options=options(env, seed))
        slots.append((i, obs))
    bar = tqdm(total=len(seeds), desc="episodes", unit="ep", disable=not progress)
    with torch.no_grad():
        while any(s is not None for s in slots):
            live = [k for k, s in enumerate(slots) if s is not None]
            actions = victim.act_batch(np.stack([slots[k][1] for k in live]))
            for k, action in zip(live, actions):
                i, _ = slots[k]
                obs, reward, terminated, truncated, info = envs[k].step(action)
                returns[i] += float(reward)
                if terminated or truncated:
                    last_infos[i] = info
                    bar.update(1)
                    if queue:
                        j, seed = queue.pop(0)
                        obs, _ = envs[k].reset(seed=seed, options=options(envs[k], seed))
                        slots[k] = (j, obs)
                    else:
                        slots[k] = None
                else:
                    slots[k] = (i, obs)
    bar.close()
    for env in envs:
        env.close()
    if final_infos is not None:
        final_infos.extend(last_infos)
    return returns


def evaluate_highway_victim(
    name: str | Victim,
    episodes: int = 100,
    seeds: Sequence[int] | None = None,
    roads: Sequence[str] = HIGHWAY_ROADS,
    progress: bool = True,
    n_envs: int = 10,
    env_id: str = "roadside/HighwayRoad-v0",
    max_steps: int = 1000,
) -> dict[str, dict]:
    """Per road: ``{"returns": [...], "finished": [bool, ...]}``, one per seed, in seed order.

    Each episode starts from :func:`highway_start_options` of its seed; it counts as
    finished when the env reports ``info["road_finished"]`` (the road end reached on the road).
    """
    victim = load_victim(name) if isinstance(name, str) else name
    out = {}
    for road in roads:
        infos: list = []
        returns = evaluate_victim(victim, episodes=episodes, seeds=seeds, progress=progress,
                                  n_envs=n_envs, env_id=env_id, max_steps=max_steps,
                                  env_kwargs={"road": road}, reset_options=highway_start_options,
                                  final_infos=infos)
        out[road] = {"returns": returns,
                     "finished": [bool(i is not None and i.get("road_finished")) for i in infos]}
    return out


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


def add_victim(
    name: str,
    weights: Path,
    record: dict,
    *,
    family: str = "carracing",
    env_id: str = "roadside/CarRacing-v0",
    algorithm: str = "BC + DAgger from the privileged expert, SB3 PPO ActorCriticCnnPolicy",
    episodes: int = 100,
    zoo_dir: Path | None = None,
) -> ZooEntry:
    """Copy ``weights`` into the zoo, evaluate them on the test seeds and write the entry.

    ``record`` is the JSON the training script wrote beside the weights.
    """
    zoo = Path(zoo_dir or ZOO_DIR)
    zoo.mkdir(parents=True, exist_ok=True)
    file = f"{name}.pt"
    dest = zoo / file
    tmp = dest.with_suffix(".pt.tmp")
    shutil.copyfile(weights, tmp)
    os.replace(tmp, dest)
    seeds = TEST_SEEDS[:episodes]
    per_road = None
    if family == "highway":
        results = evaluate_highway_victim(Victim.from_state_dict_file(dest), seeds=seeds,
                                          env_id=env_id)
        returns = [r for road in results.values() for r in road["returns"]]
        per_road = {road: {"finished": round(float(np.mean(res["finished"])), 4),
                           "episodes": len(res["finished"]),
                           "mean_return": round(float(np.mean(res["returns"])), 2)}
                    for road, res in results.items()}
    else:
        returns = evaluate_victim(Victim.from_state_dict_file(dest), seeds=seeds, env_id=env_id)
    entry = ZooEntry(
        name=name,
        family=family,
        env_id=env_id,
        algorithm=algorithm,
        architecture=(
            "SB3 ActorCriticCnnPolicy: NatureCNN (shared) + 64-64 MLP heads; "
            "input 4x96x96 grayscale in [0, 1]; log_std -2"
        ),
        training_command=record["command"],
        training_wall_time_s=float(record["wall_time_s"]),
        train_track_seeds=tuple(record["train_track_seeds"]),
        test_return=summarize(returns, list(seeds)),
        file=file,
        size_bytes=dest.stat().st_size,
        sha256=sha256_of(dest),
        test_per_road=per_road,
    )
    entries = _read_index(zoo)
    entries[name] = entry
    _write_index(entries, zoo)
    return entry


if __name__ == "__main__":  # python -m roadside.baselines.zoo NAME WEIGHTS.pt [highway]
    import sys

    w = Path(sys.argv[2])
    record = json.loads(w.with_suffix(".json").read_text())
    if len(sys.argv) > 3 and sys.argv[3] == "highway":
        e = add_victim(sys.argv[1], w, record, family="highway", env_id="roadside/HighwayRoad-v0",
                       algorithm="BC + DAgger from HighwayExpert (pure pursuit), "
                                 "SB3 PPO ActorCriticCnnPolicy")
    else:
        e = add_victim(sys.argv[1], w, record)
    print(json.dumps(asdict(e), indent=2))
