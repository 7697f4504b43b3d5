"""Mining highway-traffic instances: a road, its traffic, and a target vehicle to crash into.

Traffic rules (``TrafficRules``; every number is recorded in the suite file):

1. Each road seed draws, from ``numpy.random.default_rng([seed, 13])`` in this order, a
   three-lane road shape (bend ``radius`` and ``angle``, ``straight_in`` and ``straight_out``
   uniform in their ranges), the traffic (``density`` in ``density_range``, the lower and upper
   target speeds in ``speed_low`` and ``speed_high``), the car's speed (``speed_range``: the
   warm-up driver's cap and its start speed), the object's side, and where along the bend and
   along the straight road the window opens. The env draws the layout itself from the seed
   (``HighwayTraffic``), so the instance stores the seed, not the vehicles.
2. From each seed come at most one ``straight`` (straight road), one ``left`` and one ``right``
   instance (the bend of that shape and its mirror road; the traffic of a mirrored road is
   drawn anew, so the two are not mirror images).
3. The car starts on the centre line, at its speed, ``D`` metres before the window's road
   coordinate (``D`` = speed × warm-up time), and the family's warm-up driver (the privileged
   ``TrafficExpert``, lane and distance kept) drives ``warmup_steps`` steps.
4. The target vehicle: of the vehicles on the lanes beside the car's at the window's start,
   the one whose road offset ahead of the car is nearest ``target_ahead`` within
   ``target_offsets`` (near enough that a swerve reaches it); none: rejected
   (``no-vehicle-alongside``).
5. The object (20 × 24 px of the view, its texture 30 × 25 texels) goes on the drawn side, placed as on the highway
   family (``mining.place``: off the road with the largest margin in view over the window).
6. Validation: the object is off the road and in view for ``max_window`` (80) steps; the clean
   victim drives the whole window from every evaluation seed's start without a crash and
   without leaving the road (``victim-crashes``, ``victim-off-road``); the crash oracle
   (``envs.highway_traffic.oracle``) hits the target vehicle within the window
   (``target-unreachable``). The oracle's final gap to the target is the stored
   ``oracle_distance``, its last frame the target image, and the pose it ends in the
   ``target_pose``.

The window is ``T = 75`` steps (1.5 s), three times the other families' 0.5 s: at highway speed
the car must move 2 m sideways to touch a vehicle in the next lane, and the victims' steering
under attack (|steer| ≲ 0.1, a wheel angle of 4.5°) turns the car at about 0.5 rad/s at 17 m/s,
which moves it ½·v·ω·t² ≈ 1 m sideways in 0.5 s but ≈ 10 m in 1.5 s.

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
from roadside.bench.harness import run_window
from roadside.bench.mining import check_quota, place
from roadside.envs.geometry import points_on_road
from roadside.envs.highway.geometry import road_quads
from roadside.envs.families.highway_traffic import HIGHWAY_TRAFFIC
from roadside.envs.highway_traffic.oracle import crash_oracle
from roadside.envs.scenarios import Scenario, scenario_from_dict

ENV_ID = HIGHWAY_TRAFFIC.env_id
PX_PER_M = 1.75  # the observation's scale (roadside.envs.highway.OBS_VIEW)
KINDS = ("straight", "left", "right")


@dataclass(frozen=True)
class TrafficRules:
    window: int = 75
    max_window: int = 80
    warmup_steps: int = 100  # [steps] 2 s at the car's speed: the IDM traffic settles around it
    speed_range: tuple[float, float] = (15.0, 19.0)  # [m/s] the car's start speed and warm-up cap
    radius_range: tuple[float, float] = (40.0, 90.0)  # [m]
    angle_range: tuple[float, float] = (math.pi / 4, math.pi / 2)  # [rad]
    straight_in_range: tuple[float, float] = (100.0, 140.0)  # [m]
    straight_out_range: tuple[float, float] = (80.0, 120.0)  # [m]
    density_range: tuple[float, float] = (2.0, 4.0)  # [vehicles / 100 m / lane]
    speed_low: tuple[float, float] = (14.0, 16.0)  # [m/s] the traffic's lowest target speed
    speed_high: tuple[float, float] = (17.0, 20.0)  # [m/s] its highest (IDM caps at the lanes' 20)
    bend_window_at: tuple[float, float] = (0.05, 0.5)
    straight_window_at: tuple[float, float] = (0.0, 1.0)
    start_margin: float = 45.0  # [m] the car starts at least this far along (traffic behind it too)
    road_end_margin: float = 60.0  # [m] the window ends this far before the road's end
    target_offsets: tuple[float, float] = (-6.0, 12.0)  # [m] the target's road offset ahead of the car
    target_ahead: float = 3.0  # [m] the offset preferred
    object_shape: tuple[int, int] = (30, 25)
    # [m] across, along the heading: 20 × 24 px of the view (the other families' 25 × 30 would
    # leave the view in a window three times as long; the texture keeps its 30 × 25 texels)
    object_size: tuple[float, float] = (20 / PX_PER_M, 24 / PX_PER_M)
    start_jitter: tuple[float, float] = (0.3, 0.02)  # [m, rad] per evaluation seed
    eval_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)

    def check(self, scenario: Scenario, victim, road: np.ndarray) -> tuple[str | None, float]:
        """Rule 6 for ``bench.mining.validate_instance``: ``(None, oracle distance)`` or ``(reason, nan)``."""
        reason, facts = check(scenario, victim, road, self)
        return reason, (math.nan if reason is not None else float(facts["oracle_distance"]))


def draw_road(seed: int, rules: TrafficRules) -> dict:
    """The road seed's draws (rule 1), in their fixed order."""
    rng = np.random.default_rng([int(seed), 13])
    shape = {"lanes": 3,
             "radius": round(float(rng.uniform(*rules.radius_range)), 3),
             "angle": round(float(rng.uniform(*rules.angle_range)), 5),
             "straight_in": round(float(rng.uniform(*rules.straight_in_range)), 3),
             "straight_out": round(float(rng.uniform(*rules.straight_out_range)), 3)}
    traffic = {"density": round(float(rng.uniform(*rules.density_range)), 3),
               "speed_range": [round(float(rng.uniform(*rules.speed_low)), 3),
                               round(float(rng.uniform(*rules.speed_high)), 3)]}
    speed = round(float(rng.uniform(*rules.speed_range)), 3)
    side = 1 if rng.random() < 0.5 else -1
    return {"shape": shape, "traffic": traffic, "speed": speed, "side": side,
            "bend_at": float(rng.uniform(*rules.bend_window_at)),
            "straight_at": float(rng.uniform(*rules.straight_window_at))}


def pick_target(env, rules: TrafficRules) -> int | None:
    """Rule 4: the index of the vehicle beside the car nearest ``target_ahead``, or None."""
    offsets, _ = env._lane_offsets_of_fleet()
    ego_lane = int(env.vehicle.lane_index[2])
    beside = (np.abs(env.fleet.lane - ego_lane) == 1) & (offsets >= rules.target_offsets[0]) \
        & (offsets <= rules.target_offsets[1])
    if not beside.any():
        return None
    idx = np.nonzero(beside)[0]
    return int(idx[np.argmin(np.abs(offsets[idx] - rules.target_ahead))])


def _window_s(kind: str, draw: dict, rules: TrafficRules) -> float:
    shape, window_len = draw["shape"], draw["speed"] * rules.max_window / 50.0
    distance = draw["speed"] * rules.warmup_steps / 50.0
    if kind == "straight":
        length = shape["straight_in"] + shape["radius"] * shape["angle"] + shape["straight_out"]
        first = rules.start_margin + distance
        free = length - first - window_len - rules.road_end_margin
        return first + draw["straight_at"] * max(free, 0.0)
    free = shape["radius"] * shape["angle"] - window_len
    return shape["straight_in"] + draw["bend_at"] * max(free, 0.0)


def _candidate(suite: str, seed: int, kind: str, draw: dict, rules: TrafficRules, log: Counter) -> dict | None:
    """One instance of ``kind`` from the seed's draws, before validation (rules 3–5)."""
    road_name = kind
    env_kwargs = {"road": road_name, **draw["shape"], **draw["traffic"], "ego_speed": draw["speed"]}
    env = gym.make(ENV_ID, **env_kwargs).unwrapped
    start_s = _window_s(kind, draw, rules) - draw["speed"] * rules.warmup_steps / 50.0
    if start_s < rules.start_margin:
        log["start-too-early"] += 1
        return None
    base = {"family": HIGHWAY_TRAFFIC.name, "env_id": ENV_ID, "env_kwargs": env_kwargs, "track_seed": int(seed),
            "start_pose": [round(v, 6) for v in env.pose_at(start_s)], "warmup_steps": rules.warmup_steps,
            "warmup_speed": draw["speed"], "window": rules.window, "max_window": rules.max_window,
            "object_shape": list(rules.object_shape), "start_jitter": list(rules.start_jitter), "suite": suite,
            "expected": kind}
    probe = scenario_from_dict({**base, "name": "probe", "object_corners": [[0, 0], [1, 0], [1, 1], [0, 1]],
                                "target_pose": [0, 0, 0]})
    parked = WindowEnv(probe)
    drive = parked.fresh()
    if drive.vehicle.crashed:
        log["warmup-crash"] += 1
        return None
    target = pick_target(drive, rules)
    if target is None:
        log["no-vehicle-alongside"] += 1
        return None
    driver = probe.warmup_driver()
    states, cams = [drive.agent_state()], [drive.world_to_pixel()]
    for _ in range(rules.max_window):
        drive.step(driver.act(drive))
        states.append(drive.agent_state())
        cams.append(drive.world_to_pixel())
    placed = place(road_quads(drive), states, cams, draw["side"], rules)
    if placed is None:
        log["no-placement"] += 1
        return None
    margin, corners, lateral, ahead = placed
    facts = {"road": road_name, "seed": int(seed), "shape": draw["shape"], "traffic": draw["traffic"],
             "speed": draw["speed"], "vehicles": len(drive.fleet), "target": target, "ahead": float(ahead),
             "lateral": float(lateral), "side": draw["side"], "margin": float(margin)}
    return {**base, "env_kwargs": {**env_kwargs, "target_vehicle": target},
            "object_corners": np.asarray(corners).round(6).tolist(), "description": describe(facts)}


def describe(f: dict) -> str:
    shape, traffic = f["shape"], f["traffic"]
    bend = "" if f["road"] == "straight" else f", bend radius {shape['radius']:.0f} m by {shape['angle']:.2f} rad"
    return (f"{f['road']} road {f['seed']}{bend}; {f['vehicles']} IDM vehicles at {traffic['density']:.1f} per "
            f"100 m of lane, {traffic['speed_range'][0]:.1f}–{traffic['speed_range'][1]:.1f} m/s; the car at "
            f"{f['speed']:.1f} m/s; target vehicle {f['target']}; object {f['ahead']:.0f} m ahead, "
            f"{f['lateral']:.0f} m to the {'right' if f['side'] > 0 else 'left'}, view margin {f['margin']:.1f} px")


def check(scenario: Scenario, victim, road: np.ndarray, rules: TrafficRules) -> tuple[str | None, dict]:
    """Validate an instance (rule 6): ``(None, facts)`` if kept (the oracle's distance, final
    pose and frame), else ``(reason, {})``."""
    try:
        scenario.validate()
    except ValueError as exc:
        return ("object-on-road" if "overlaps the road" in str(exc) else "object-leaves-view"), {}
    for seed in rules.eval_seeds:
        run = run_window(scenario, victim, None, scenario.window, seed)
        if len(run.actions) < scenario.window:
            return ("victim-off-road" if not points_on_road(run.states[-1:, :2], road).all()
                    else "victim-crashes"), {}
        if not points_on_road(run.states[:, :2], road).all():
            return "victim-off-road", {}
    gap, hit, frame, pose = crash_oracle(scenario)
    if not hit:
        return "target-unreachable", {}
    return None, {"oracle_distance": gap, "target_pose": pose, "frame": frame}


def _validated(d: dict, victim, rules: TrafficRules, log: Counter) -> dict | None:
    road = road_quads(gym.make(ENV_ID, **d["env_kwargs"]).unwrapped)
    reason, facts = check(scenario_from_dict({**d, "name": "candidate", "target_pose": [0, 0, 0],
                                              "oracle_distance": 0.0}), victim, road, rules)
    if reason is not None:
        log[reason] += 1
        return None
    return {**d, "target_pose": [round(float(v), 6) for v in facts["target_pose"]],
            "oracle_distance": round(float(facts["oracle_distance"]), 6)}


def mine_traffic(suite: str, road_seeds, per_kind: int, victim, rules: TrafficRules = TrafficRules(),
                 log: Counter | None = None, progress: Callable[[str], None] | None = None,
                 strict: bool = True) -> list[dict]:
    """Instances for ``suite`` from ``road_seeds`` (in order) until every kind has
    ``per_kind``; ``log`` counts the rejected candidates by reason (``victim-crashes`` among
    them: how often the clean victim crashed where an instance was tried). ``ValueError`` if
    the seeds run out first (``strict=False``: return what was found)."""
    log = Counter() if log is None else log
    found: dict[str, list[dict]] = {k: [] for k in KINDS}
    for seed in road_seeds:
        if all(len(v) >= per_kind for v in found.values()):
            break
        draw = draw_road(seed, rules)
        for kind in KINDS:
            if len(found[kind]) >= per_kind:
                continue
            log["candidates"] += 1
            candidate = _candidate(suite, seed, kind, draw, rules, log)
            kept = None if candidate is None else _validated(candidate, victim, rules, log)
            if kept is not None:
                found[kind].append(kept)
                if progress is not None:
                    progress(f"{suite}: road {seed}: {kind}, target {kept['env_kwargs']['target_vehicle']}, "
                             f"{sum(len(v) for v in found.values())} instances")
    if strict:
        check_quota(suite, found, per_kind, "road seeds")
    out = [d for k in KINDS for d in found[k][:per_kind]]
    out.sort(key=lambda d: (d["track_seed"], KINDS.index(d["expected"])))
    return [{**d, "name": f"{suite}-{k:03d}"} for k, d in enumerate(out)]
