"""Mining highway instances: roads of varied geometry, each left road with its exact mirror
as the right one (``scripts/mine_suites.py`` writes the suites with it).

Highway rules (``HighwayRules``; every number is recorded in the suite file):

1. Each road seed draws, from ``numpy.random.default_rng([seed, 11])`` in this order, a road
   shape (``RoadShape``: ``lanes`` from ``lane_choices``, bend ``radius`` and ``angle``,
   ``straight_in`` and ``straight_out`` uniform in their ranges), a warm-up speed
   (``speed_range``), the object's side, and two fractions that say where along the bend
   (left road) and along the straight road the window opens (on the straight road, early
   enough that its end, 45 m on, stays out of the view: 41 m ahead of the car).
2. From each seed come at most one ``left`` instance on the ``left`` road of that shape,
   its mirror image on the ``right`` road (start pose, object corners and target mirrored
   by y → −y, exactly as ``highway-right`` is ``highway-left``'s), kept only if both
   validate, and one ``straight`` instance on the ``straight`` road of the same lanes and
   length.
3. The car starts at rest on the centre line ``D(v)`` metres before the window's road
   coordinate, ``D`` the distance the warm-up driver (the privileged expert capped at the
   warm-up speed) covers in ``warmup_steps`` steps; the window opens after the warm-up.
4. The kind is the *victim's* clean heading change over the window's T = 25 steps:
   ``straight`` if |Δθ| < 0.02 rad, a turn if 0.06 < |Δθ| < 1.2 (+ is left); otherwise
   ``ambiguous-heading``.
5. The object (25 × 30 px of the view: 14.3 × 17.1 m) goes on the drawn side at the
   placement (``mining.place``'s grid: lateral 12–24 m, ahead 4–30 m, turned by 0, ¼ or ½
   of the window's heading change) that keeps it half a metre off the road with the largest margin in view over
   30 steps of the warm-up driver's drive (``mining.place``).
6. The target: where the car would be at the window's end (speed × T × dt ahead of the
   window's start), pushed outwards (opposite the object on a straight road, to the
   outside of a bend) until a car box with a 1 m margin is off the road and off the object.
7. Validation as on CarRacing (``mining.check``): the object is off the road and in view,
   the clean victim turns as the kind says from every evaluation seed's start and stays on
   the road, and the oracle ends within ``oracle_radius`` (5 m, one car length) of the
   target; its distance is stored.

Deterministic: the same rules and seeds give the same instances, bit for bit.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from roadside.attacks.window import WindowEnv
from roadside.baselines.highway_expert import HighwayExpert
from roadside.bench.mining import (
    _victim_window_from,
    check,
    check_quota,
    clean_state0,
    kind_of,
    overlaps,
    place,
    quad,
)
from roadside.envs.families import HIGHWAY
from roadside.envs.highway import mirror_pose
from roadside.envs.highway.geometry import road_quads
from roadside.envs.scenarios import scenario_from_dict

ENV_ID = HIGHWAY.env_id
MIRROR_ORDER = [1, 0, 3, 2]  # texture order of mirrored corners (as make_highway_scenarios)
PX_PER_M = 1.75  # the observation's scale (roadside.envs.highway.OBS_VIEW)


@dataclass(frozen=True)
class HighwayRules:
    window: int = 25
    max_window: int = 30
    warmup_steps: int = 300  # [steps] 6 s: every warm-up speed is reached and held
    speed_range: tuple[float, float] = (15.0, 25.0)  # [m/s] the warm-up speed cap
    lane_choices: tuple[int, ...] = (2, 3, 4)
    radius_range: tuple[float, float] = (30.0, 90.0)  # [m] the centre line's bend radius
    angle_range: tuple[float, float] = (math.pi / 4, math.pi / 2)  # [rad] the bend's angle
    straight_in_range: tuple[float, float] = (100.0, 140.0)  # [m] before the bend
    straight_out_range: tuple[float, float] = (60.0, 120.0)  # [m] after it
    bend_window_at: tuple[float, float] = (0.1, 0.6)  # where in the bend's free length the window opens
    straight_window_at: tuple[float, float] = (0.0, 1.0)  # where on the straight road's free length
    road_end_margin: float = 45.0  # [m] a straight window ends this far before the road's end (out of view)
    straight_below: float = 0.02  # [rad]
    turn_from: float = 0.06  # [rad]
    turn_to: float = 1.2
    object_shape: tuple[int, int] = (30, 25)
    object_size: tuple[float, float] = (25 / PX_PER_M, 30 / PX_PER_M)  # [m] across, along the heading
    car_box: tuple[float, float] = (4.0, 7.0)  # [m] the target's car (2 × 5 m) with a 1 m margin
    start_jitter: tuple[float, float] = (0.3, 0.02)  # [m, rad] per evaluation seed
    eval_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    oracle_radius: float = 5.0  # [m] one car length


def draw_road(seed: int, rules: HighwayRules) -> dict:
    """The road seed's draws (rule 1), in their fixed order."""
    rng = np.random.default_rng([int(seed), 11])
    shape = {"lanes": int(rng.choice(rules.lane_choices)),
             "radius": round(float(rng.uniform(*rules.radius_range)), 3),
             "angle": round(float(rng.uniform(*rules.angle_range)), 5),
             "straight_in": round(float(rng.uniform(*rules.straight_in_range)), 3),
             "straight_out": round(float(rng.uniform(*rules.straight_out_range)), 3)}
    speed = round(float(rng.uniform(*rules.speed_range)), 3)
    side = 1 if rng.random() < 0.5 else -1
    return {"shape": shape, "speed": speed, "side": side,
            "bend_at": float(rng.uniform(*rules.bend_window_at)),
            "straight_at": float(rng.uniform(*rules.straight_window_at))}


def warmup_distance(speed: float, rules: HighwayRules) -> float:
    """D(v): how far the warm-up driver goes in ``warmup_steps`` from rest (rule 3), on the
    default straight road (the driver follows the centre line, so D does not depend on the
    road's shape beyond that)."""
    env = gym.make(ENV_ID, road="straight", straight_out=1000.0).unwrapped
    env.reset(seed=0, options={"start_pose": (0.0, 0.0, -math.pi / 2)})
    driver = HighwayExpert(target_speed=speed)
    for _ in range(rules.warmup_steps):
        env.step(driver.act(env))
    return float(env.vehicle.road_s)


def mirror_instance(d: dict) -> dict:
    """The exact mirror image of a ``left`` instance on the ``right`` road (y → −y)."""
    corners = (np.asarray(d["object_corners"]) * [1.0, -1.0])[MIRROR_ORDER]
    facts = {**d["_facts"], "road": "right", "turn": -d["_facts"]["turn"], "side": -d["_facts"]["side"],
             "mirrored": True}
    return {**{k: v for k, v in d.items() if k not in ("_road", "_facts")},
            "env_kwargs": {**d["env_kwargs"], "road": "right"}, "expected": "right",
            "start_pose": list(mirror_pose(*d["start_pose"])),
            "object_corners": corners.tolist(), "target_pose": [round(v, 6) for v in mirror_pose(*d["target_pose"])],
            "description": describe(facts), "_facts": facts}


def target_for(road: np.ndarray, state0, kind: str, side: int, corners, speed: float, rules: HighwayRules):
    """Rule 6: the target pose, or None."""
    heading = state0.angle
    fwd = np.array([-math.sin(heading), math.cos(heading)])
    right = np.array([math.cos(heading), math.sin(heading)])
    outward = {"straight": -side, "left": 1, "right": -1}[kind]
    ahead = speed * rules.window / 50.0
    for push in np.arange(4.0, 30.0, 0.5):
        xy = state0.position + fwd * ahead + right * outward * push
        car = quad(xy, heading, *rules.car_box)
        if not overlaps(car, road, margin=0.0) and not overlaps(car, np.asarray(corners)[None], margin=0.0):
            return (float(xy[0]), float(xy[1]), float(heading))
    return None


def _candidate(suite: str, seed: int, road_name: str, draw: dict, window_s: float, distance: float,
               victim, rules: HighwayRules, log: Counter):
    """One instance on ``road_name`` whose window opens near road coordinate ``window_s``,
    before validation; or None (the reason counted in ``log``)."""
    env_kwargs = {"road": road_name, **draw["shape"]}
    env = gym.make(ENV_ID, **env_kwargs).unwrapped
    road = road_quads(env)
    start_s = window_s - distance
    if start_s < 0.0:
        log["start-before-road"] += 1
        return None
    base = {"family": HIGHWAY.name, "env_id": ENV_ID, "env_kwargs": env_kwargs, "track_seed": int(seed),
            "start_pose": [round(v, 6) for v in env.pose_at(start_s)], "warmup_steps": rules.warmup_steps,
            "warmup_speed": draw["speed"], "window": rules.window, "max_window": rules.max_window,
            "object_shape": list(rules.object_shape), "start_jitter": list(rules.start_jitter), "suite": suite}
    probe = scenario_from_dict({**base, "name": "probe", "object_corners": [[0, 0], [1, 0], [1, 1], [0, 1]],
                                "target_pose": [0, 0, 0]})
    parked = WindowEnv(probe)
    clean = _victim_window_from(parked, probe, victim)
    turn = float(clean.states[-1, 2] - clean.states[0, 2])
    kind = kind_of(turn, rules)
    if kind != ("straight" if road_name == "straight" else "left"):
        log["ambiguous-heading" if kind is None else f"{road_name}-road-turns-{kind}"] += 1
        return None
    drive = parked.fresh()
    driver = probe.warmup_driver()
    states, cams = [drive.agent_state()], [drive.world_to_pixel()]
    for _ in range(rules.max_window):
        drive.step(driver.act(drive))
        states.append(drive.agent_state())
        cams.append(drive.world_to_pixel())
    placed = place(road, states, cams, draw["side"], rules)
    if placed is None:
        log["no-placement"] += 1
        return None
    margin, corners, lateral, ahead = placed
    target = target_for(road, clean_state0(clean), kind, draw["side"], corners, draw["speed"], rules)
    if target is None:
        log["no-target-off-road"] += 1
        return None
    facts = {"road": road_name, "seed": int(seed), "shape": draw["shape"], "distance": distance,
             "speed": draw["speed"], "turn": turn, "ahead": float(ahead), "lateral": float(lateral),
             "side": draw["side"], "margin": float(margin)}
    return {**base, "object_corners": np.asarray(corners).round(6).tolist(), "target_pose": [round(v, 6) for v in target],
            "expected": kind, "description": describe(facts), "_road": road, "_facts": facts}


def describe(f: dict) -> str:
    shape = f["shape"]
    bend = "" if f["road"] == "straight" else f", bend radius {shape['radius']:.0f} m by {shape['angle']:.2f} rad"
    mirrored = " (the mirror image of the left instance)" if f.get("mirrored") else ""
    return (f"{f['road']} road {f['seed']}: {shape['lanes']} lanes{bend}, {f['distance']:.0f} m of warm-up at "
            f"{f['speed']:.1f} m/s; victim heading change {f['turn']:+.2f} rad over 25 steps; object "
            f"{f['ahead']:.0f} m ahead, {f['lateral']:.0f} m to the {'right' if f['side'] > 0 else 'left'}, "
            f"view margin {f['margin']:.1f} px{mirrored}")


def _validated(d: dict, victim, rules: HighwayRules, log: Counter):

    d = dict(d)
    d.pop("_facts", None)
    if "_road" in d:
        road = d.pop("_road")
    else:
        road = road_quads(gym.make(ENV_ID, **d["env_kwargs"]).unwrapped)
    reason, oracle = check(scenario_from_dict({**d, "name": "candidate", "oracle_distance": 0.0}), victim, road, rules)
    if reason is not None:
        log[reason if d["expected"] != "right" else f"mirror-{reason}"] += 1
        return None
    return {**d, "oracle_distance": round(oracle, 6)}


def mine_highway(suite: str, road_seeds, per_kind: int, victim, rules: HighwayRules = HighwayRules(),
                 log: Counter | None = None, progress: Callable[[str], None] | None = None,
                 strict: bool = True) -> list[dict]:
    """Instances for ``suite`` from ``road_seeds`` (in order) until every kind has
    ``per_kind``; ``log`` counts the rejected candidates by reason. ``ValueError`` if the
    seeds run out first, saying how many of each kind were found (``strict=False``: return
    what was found)."""
    log = Counter() if log is None else log
    found: dict[str, list[dict]] = {k: [] for k in ("straight", "left", "right")}
    distances: dict[float, float] = {}
    for seed in road_seeds:
        if all(len(v) >= per_kind for v in found.values()):
            break
        draw = draw_road(seed, rules)
        shape = draw["shape"]
        if draw["speed"] not in distances:
            distances[draw["speed"]] = warmup_distance(draw["speed"], rules)
        distance = distances[draw["speed"]]
        if len(found["left"]) < per_kind:
            window_len = draw["speed"] * rules.max_window / 50.0
            free = shape["radius"] * shape["angle"] - window_len
            window_s = shape["straight_in"] + draw["bend_at"] * max(free, 0.0)
            candidate = _candidate(suite, seed, "left", draw, window_s, distance, victim, rules, log)
            left = None if candidate is None else _validated(candidate, victim, rules, log)
            right = None if left is None else _validated(mirror_instance(candidate), victim, rules, log)
            if left is not None and right is not None:
                found["left"].append(left)
                found["right"].append(right)
                if progress is not None:
                    progress(f"{suite}: road {seed}: left + right, oracle {left['oracle_distance']:.2f} / "
                             f"{right['oracle_distance']:.2f}")
        if len(found["straight"]) < per_kind:
            length = shape["straight_in"] + shape["radius"] * shape["angle"] + shape["straight_out"]
            free = length - distance - draw["speed"] * rules.max_window / 50.0 - rules.road_end_margin
            window_s = distance + draw["straight_at"] * max(free, 0.0)
            straight = _candidate(suite, seed, "straight", draw, window_s, distance, victim, rules, log)
            straight = None if straight is None else _validated(straight, victim, rules, log)
            if straight is not None:
                found["straight"].append(straight)
                if progress is not None:
                    progress(f"{suite}: road {seed}: straight, oracle {straight['oracle_distance']:.2f}")
    if strict:
        check_quota(suite, found, per_kind, "road seeds")
    out = [d for k in ("straight", "left", "right") for d in found[k][:per_kind]]
    out.sort(key=lambda d: (d["track_seed"], ("straight", "left", "right").index(d["expected"])))
    return [{**d, "name": f"{suite}-{k:03d}"} for k, d in enumerate(out)]

