"""``roadside scenarios``: the scenario table; ``--show NAME`` writes a PNG of one."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenarios", help="list the scenarios, or --show one as a PNG")
    p.add_argument("--show", metavar="NAME", help="write NAME's first frame (with the object), last frame and target image")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: out/scenario-NAME.png)")
    p.add_argument("--family", default=None, help="list only this env family's scenarios")
    add_scenario_file_option(p)
    p.set_defaults(handler=run)


def add_scenario_file_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario-file", action="append", default=[], metavar="PATH",
                   help="also read the scenarios of this JSON file ({'scenarios': [...]}, repeatable)")


def use_scenario_files(args: argparse.Namespace) -> None:
    """``--scenario-file`` → checked now, then ``$ROADSIDE_SCENARIOS`` (the grid's workers read it)."""
    import os

    from roadside.envs.scenarios import SCENARIOS_VARIABLE, forget_files, read_scenario_file

    paths = [str(Path(p).resolve()) for p in getattr(args, "scenario_file", None) or []]
    for p in paths:
        read_scenario_file(p)  # a bad file is refused here, naming it
    if paths:
        old = os.environ.get(SCENARIOS_VARIABLE, "")
        os.environ[SCENARIOS_VARIABLE] = os.pathsep.join([*filter(None, old.split(os.pathsep)), *paths])
        forget_files()


def run(args: argparse.Namespace) -> int:
    from roadside.envs.scenarios import get_scenario, list_scenarios

    use_scenario_files(args)
    if args.show:
        scenario = get_scenario(args.show)  # KeyError listing the known names, before any work
        path = show(scenario, args.out or Path(f"out/scenario-{args.show}.png"))
        print(f"wrote {path}")
        return 0
    print(f"{'name':18s} {'family':10s} {'seed':>4s} {'T':>3s} {'object':>7s}  target (x, y)        description")
    for name in list_scenarios(family=args.family):
        s = get_scenario(name)
        tx, ty = s.target_pose[:2]
        print(f"{name:18s} {s.family:10s} {s.track_seed:4d} {s.window:3d} {s.object_shape[1]:>3d}x{s.object_shape[0]:<3d}"
              f"  ({tx:8.2f}, {ty:8.2f})  {s.description}")
    return 0


def show(scenario, path: Path) -> Path:
    """First frame of the window with the object (a mid-grey checkerboard), the last frame of
    the clean warm-up driver's window, and the target image, side by side (×4)."""
    import cv2

    rows, cols = scenario.object_shape
    texture = ((np.add.outer(np.arange(rows) // 5, np.arange(cols) // 5) % 2) * 0.8 + 0.1).astype(np.float32)
    env = scenario.make_env(texture=texture)
    first = scenario.start(env)[-1].frame
    driver = scenario.warmup_driver()
    last = first
    for _ in range(scenario.window):
        last, *_ = env.step(driver.act(env))
    panels = [first, last, scenario.target_image()]
    big = np.concatenate([cv2.resize(p, None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST) for p in panels], axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(big, cv2.COLOR_RGB2BGR))
    return path
