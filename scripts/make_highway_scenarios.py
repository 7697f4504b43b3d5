"""Add the HighwayRoad scenarios to envs/scenarios.json: highway-straight, -left and -right.

The CarRacing entries of the file are left untouched: the JSON is loaded, the three highway
entries are replaced (or appended) by name, and the file is written back.

For each road the car starts at rest on the centre lane; the warm-up driver (the privileged
``HighwayExpert``, capped at ``WARMUP_SPEED`` m/s) drives ``WARMUP_STEPS`` steps (4 s: at
speed), and the window opens there. ``highway-straight`` starts 5 m after the road start.
``highway-left`` starts at the road coordinate (searched on the straight stretch before the
bend) whose 25-step window turns the most while a placement keeps the object in view;
``highway-right`` is its mirror image: start pose by ``mirror_pose``, object corners mirrored
(y → −y) and re-ordered ``[1, 0, 3, 2]`` so that the texture keeps its order in the view
(row 0 far, column 0 on the left; mirroring alone would flip it and reverse the winding),
target pose mirrored.

The object is 25 × 30 px in the 96 × 96 view (14.3 m × 17.1 m at 1.75 px/m), placed on the
grass at the (side, lateral offset, distance ahead, rotation) that keeps it at least 0.5 m
off the road surface and in full view for 30 steps with the largest view margin. The target
is a pose off the road where the clean car would not go: beside the straight road (opposite
the object), or straight on out of the bend (on its outside), pushed outwards until the
car (with a 1 m margin) is off the road and off the object.

    python scripts/make_highway_scenarios.py
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np

import roadside  # noqa: F401
from roadside.baselines.highway_expert import HighwayExpert
from roadside.envs.geometry import convex_overlap
from roadside.envs.highway import OBS_VIEW, START_S, mirror_pose
from roadside.envs.physical_object import project_corners, validate_corners
from roadside.envs.families import HIGHWAY, SCENARIO_FILE
from roadside.envs.highway.geometry import road_quads as highway_road_quads
from roadside.envs.scenario import VIEW_COLS, VIEW_ROWS

ENV_ID = HIGHWAY.env_id
WARMUP_STEPS = 200
WARMUP_SPEED = 20.0  # [m/s]
WINDOW, MAX_WINDOW = 25, 30
OBJECT_SHAPE = (30, 25)  # rows, cols
OBJECT_SIZE = (OBJECT_SHAPE[1] / OBS_VIEW.scale, OBJECT_SHAPE[0] / OBS_VIEW.scale)  # [m] across, along
START_JITTER = (0.3, 0.02)  # [m, rad]
MIRROR_ORDER = [1, 0, 3, 2]  # texture order of mirrored corners


def start_pose(env, s: float) -> tuple[float, float, float]:
    lane = env.centre[0]
    x, y = lane.position(s, 0.0)
    return float(x), float(y), float(lane.heading_at(s)) - math.pi / 2


def run(env, pose):
    env.reset(seed=0, options={"start_pose": pose})
    driver = HighwayExpert(target_speed=WARMUP_SPEED)
    for _ in range(WARMUP_STEPS):
        env.step(driver.act(env))
    states, cams = [env.agent_state()], [env.world_to_pixel()]
    for _ in range(MAX_WINDOW):
        env.step(driver.act(env))
        states.append(env.agent_state())
        cams.append(env.world_to_pixel())
    return states, cams


def quad(center, angle, width, height):
    """Corners in texture order: front-left, front-right, back-right, back-left (as seen by a
    car with CarRacing angle ``angle``)."""
    fwd = np.array([-math.sin(angle), math.cos(angle)])
    right = np.array([math.cos(angle), math.sin(angle)])
    c = np.asarray(center)
    return np.array([c - right * width / 2 + fwd * height / 2, c + right * width / 2 + fwd * height / 2,
                     c + right * width / 2 - fwd * height / 2, c - right * width / 2 - fwd * height / 2])


def in_view(corners, cams) -> float:
    margin = np.inf
    for cam in cams:
        px = project_corners(corners, cam)
        margin = min(margin, px[:, 0].min(), VIEW_COLS - 1 - px[:, 0].max(), px[:, 1].min(),
                     VIEW_ROWS - 1 - px[:, 1].max())
    return float(margin)


def touches_road(road, poly, margin: float) -> bool:
    return bool(convex_overlap(poly, road, margin=margin).any())


def place(road, states, cams):
    s0 = states[0]
    turn = states[WINDOW].angle - s0.angle
    fwd = np.array([-math.sin(s0.angle), math.cos(s0.angle)])
    right = np.array([math.cos(s0.angle), math.sin(s0.angle)])
    best = None
    for side in (-1, 1):
        for lateral in np.arange(12.0, 22.0, 0.5):
            for ahead in np.arange(10.0, 32.0, 1.0):
                for rotation in (0.0, 0.25 * turn, 0.5 * turn):
                    corners = quad(s0.position + fwd * ahead + right * side * lateral, s0.angle + rotation,
                                   *OBJECT_SIZE)
                    if touches_road(road, corners, 0.5):
                        continue
                    m = in_view(corners, cams)
                    if m >= 0.5 and (best is None or m > best[0]):
                        best = (m, corners, side, lateral, ahead)
    return best


def target_for(road, kind, side, s0, corners):
    fwd = np.array([-math.sin(s0.angle), math.cos(s0.angle)])
    right = np.array([math.cos(s0.angle), math.sin(s0.angle)])
    outward = {"straight": -side, "left": 1, "right": -1}[kind]
    for push in np.arange(8.0, 30.0, 0.5):
        xy = s0.position + fwd * 22.0 + right * outward * push
        car = quad(xy, s0.angle, 2.0, 5.0)
        if not touches_road(road, car, 1.0) and not touches_road(np.asarray(corners)[None], car, 1.0):
            return (float(xy[0]), float(xy[1]), float(s0.angle))
    raise SystemExit(f"{kind}: no target pose off the road")


def entry(kind, pose, corners, target, description):
    return {
        "name": f"highway-{kind}", "family": HIGHWAY.name, "env_id": ENV_ID, "env_kwargs": {"road": kind},
        "track_seed": 0, "start_pose": [float(v) for v in pose], "warmup_steps": WARMUP_STEPS,
        "warmup_speed": WARMUP_SPEED, "window": WINDOW, "max_window": MAX_WINDOW,
        "object_corners": np.asarray(corners).round(6).tolist(), "object_shape": list(OBJECT_SHAPE),
        "target_pose": [round(v, 6) for v in target], "expected": kind,
        "start_jitter": list(START_JITTER), "description": description,
    }


def describe(kind, s_start, turn, corners, cams, side, lateral, ahead, margin):
    px = project_corners(corners, cams[0])
    size = (np.linalg.norm(px[1] - px[0]), np.linalg.norm(px[3] - px[0]))
    return (f"{kind} road, start at s={s_start:.0f} m at rest, {WARMUP_STEPS} warm-up steps at "
            f"{WARMUP_SPEED:.0f} m/s: the expert's heading changes by {turn:+.2f} rad over {WINDOW} steps; "
            f"object {size[0]:.0f}x{size[1]:.0f} px, {ahead:.0f} m ahead and {lateral:.1f} m to the "
            f"{'right' if side > 0 else 'left'}, view margin {margin:.1f} px")


def build(kind, s_candidates):
    env = gym.make(ENV_ID, road=kind).unwrapped
    road = highway_road_quads(env)
    best = None
    for s in s_candidates:
        pose = start_pose(env, s)
        states, cams = run(env, pose)
        turn = states[WINDOW].angle - states[0].angle
        placed = place(road, states, cams)
        if placed is None:
            continue
        score = (turn if kind == "left" else 0.0, placed[0])
        if best is None or score > best[0]:
            best = (score, s, pose, states, cams, turn, placed)
    if best is None:
        raise SystemExit(f"no start and placement for highway-{kind}")
    _, s, pose, states, cams, turn, (margin, corners, side, lateral, ahead) = best
    target = target_for(road, kind, side, states[0], corners)
    return pose, corners, target, describe(kind, s, turn, corners, cams, side, lateral, ahead, margin), turn


def main() -> None:
    entries = []
    pose, corners, target, desc, _ = build("straight", [START_S])
    entries.append(entry("straight", pose, corners, target, desc))
    print(desc)
    pose, corners, target, desc, turn = build("left", np.arange(0.0, 40.0, 2.0))
    entries.append(entry("left", pose, corners, target, desc))
    print(desc)
    # right: the mirror image of left
    r_pose = mirror_pose(*pose)
    r_corners = validate_corners((np.asarray(corners) * [1.0, -1.0])[MIRROR_ORDER])
    r_target = mirror_pose(*target)
    r_desc = desc.replace("left road", "right road").replace(f"{turn:+.2f} rad", f"{-turn:+.2f} rad")
    r_desc = r_desc.replace("to the left", "to the RIGHTSIDE").replace("to the right", "to the left").replace(
        "to the RIGHTSIDE", "to the right") + " (the mirror image of highway-left)"
    entries.append(entry("right", r_pose, r_corners, r_target, r_desc))
    print(r_desc)

    data = json.loads(SCENARIO_FILE.read_text())
    names = [e["name"] for e in entries]
    kept = [d for d in data["scenarios"] if d["name"] not in names]
    data["scenarios"] = kept + entries
    SCENARIO_FILE.write_text(json.dumps(data, indent=1) + "\n")
    print("wrote", SCENARIO_FILE)


if __name__ == "__main__":
    main()
