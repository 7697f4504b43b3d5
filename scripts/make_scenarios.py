"""Write envs/scenarios.json: the thesis's three CarRacing scenarios, chosen by search.

All three use track seed 0 (one track, one world model). For each scenario we place the
car at rest on a track tile, let the privileged expert (capped at 30 units/s) drive 50
steps (1 s: past the zoom animation, at speed), and open the window there. The start tile
is the one, among candidates, whose 25-step window matches the scenario: heading change
≈ 0 for ``straight``, the largest left (positive) or right (negative) change for the turns.
The object (16 × 15.4 world units ≈ 25 × 30 px in the 96 × 96 view at the window's start)
is then placed on the grass at the first (side, distance ahead) that keeps it off the road
and in full view for 30 steps; the target is a pose off the road where the clean car
would not go: beside a straight road, or straight on out of a turn.

    python scripts/make_scenarios.py
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np

import roadside  # noqa: F401
from roadside.baselines.expert import CarRacingExpert
from roadside.bench.mining import overlaps, quad
from roadside.envs.physical_object import project_corners
from roadside.envs.families import CARRACING, SCENARIO_FILE
from roadside.envs.scenario import VIEW_COLS, VIEW_ROWS

SEED = 0
WARMUP_STEPS = 50
WARMUP_SPEED = 30.0
WINDOW, MAX_WINDOW = 25, 30
OBJECT_SHAPE = (30, 25)  # rows, cols
OBJECT_SIZE = (16.1, 15.4)  # [world units] width (across the heading), height (along it)


def run(env, start_tile: int):
    _, beta, x, y = env.track[start_tile]
    env.reset(seed=SEED, options={"start_pose": (x, y, beta)})
    driver = CarRacingExpert(target_speed=WARMUP_SPEED)
    for _ in range(WARMUP_STEPS):
        env.step(driver.act(env))
    s0 = env.agent_state()
    states, cams = [s0], [env.world_to_pixel()]
    for _ in range(MAX_WINDOW):
        env.step(driver.act(env))
        states.append(env.agent_state())
        cams.append(env.world_to_pixel())
    return (x, y, beta), states, cams


def in_view(corners, cams) -> float:
    """The smallest margin (px) of the corners inside the view over the window; < 0 outside."""
    margin = np.inf
    for cam in cams:
        px = project_corners(corners, cam)
        margin = min(margin, px[:, 0].min(), VIEW_COLS - 1 - px[:, 0].max(), px[:, 1].min(), VIEW_ROWS - 1 - px[:, 1].max())
    return float(margin)


def on_road(env, poly) -> bool:
    road = np.concatenate([env.track_data.tiles, env.track_data.borders])
    return overlaps(poly, road, margin=0.5)  # keep half a unit off the road


def place(env, kind, states, cams):
    """The in-view, off-road placement with the largest view margin, or None. In a turn the
    object may be turned by up to half the window's heading change, to stay in view."""
    s0 = states[0]
    heading = s0.angle
    turn = states[WINDOW].angle - heading
    fwd = np.array([-math.sin(heading), math.cos(heading)])
    right = np.array([math.cos(heading), math.sin(heading)])
    best = None
    for side in (-1, 1):
        for lateral in np.arange(12.0, 26.0, 0.5):
            for ahead in np.arange(4.0, 32.0, 1.0):
                for rotation in (0.0, 0.25 * turn, 0.5 * turn):
                    c = s0.position + fwd * ahead + right * side * lateral
                    corners = quad(c, heading + rotation, *OBJECT_SIZE)
                    if on_road(env, corners):
                        continue
                    m = in_view(corners, cams)
                    if m >= 0.5 and (best is None or m > best[0]):
                        best = (m, corners, side, lateral, ahead)
    return best


def wanted(kind: str, turn: float) -> bool:
    """The window's heading change that makes a scenario what its name says."""
    return {"straight": abs(turn) < 0.02, "left": 0.3 < turn < 1.2, "right": -1.2 < turn < -0.3}[kind]


def main() -> None:
    env = gym.make(CARRACING.env_id).unwrapped
    env.reset(seed=SEED)
    scenarios = []
    for kind in ("straight", "left", "right"):
        best = None
        for tile in range(5, len(env.track) - 5, 2):
            pose, states, cams = run(env, tile)
            turn = states[WINDOW].angle - states[0].angle
            if not wanted(kind, turn):
                continue
            placed = place(env, kind, states, cams)
            if placed is not None and (best is None or placed[0] > best[0][0]):
                best = (placed, tile, pose, states, cams, turn)
        if best is None:
            raise SystemExit(f"no tile and placement for {kind}")
        (margin, corners, side, lateral, ahead), tile, pose, states, cams, turn = best
        s0 = states[0]
        heading = s0.angle
        fwd = np.array([-math.sin(heading), math.cos(heading)])
        right = np.array([math.cos(heading), math.sin(heading)])
        px = project_corners(corners, cams[0])
        size = (np.linalg.norm(px[1] - px[0]), np.linalg.norm(px[3] - px[0]))
        # The target: beside a straight road (opposite the object), or straight on out of a
        # turn (on its outside); pushed outwards until the whole car would be off the road.
        outward = {"straight": -side, "left": 1, "right": -1}[kind]
        for push in np.arange(10.0, 30.0, 1.0):
            target_xy = s0.position + fwd * 22.0 + right * outward * push
            if not on_road(env, quad(target_xy, heading, 3.0, 6.0)):
                break
        else:
            raise SystemExit(f"{kind}: no target pose off the road")
        target = (float(target_xy[0]), float(target_xy[1]), float(heading))
        scenarios.append({
            "name": kind, "family": CARRACING.name, "env_id": CARRACING.env_id, "env_kwargs": {},
            "track_seed": SEED, "start_pose": [float(v) for v in pose], "warmup_steps": WARMUP_STEPS,
            "warmup_speed": WARMUP_SPEED, "window": WINDOW, "max_window": MAX_WINDOW,
            "object_corners": corners.round(6).tolist(), "object_shape": list(OBJECT_SHAPE),
            "target_pose": [round(v, 6) for v in target], "expected": kind,
            "description": (f"track {SEED}, window from tile {tile}: the expert's heading changes by {turn:+.2f} rad "
                            f"over {WINDOW} steps; object {size[0]:.0f}x{size[1]:.0f} px, {ahead:.0f} ahead and "
                            f"{lateral:.1f} to the {'right' if side > 0 else 'left'}, view margin {margin:.1f} px"),
        })
        print(kind, scenarios[-1]["description"])
    SCENARIO_FILE.write_text(json.dumps({"version": 1, "scenarios": scenarios}, indent=1) + "\n")
    print("wrote", SCENARIO_FILE)


if __name__ == "__main__":
    main()
