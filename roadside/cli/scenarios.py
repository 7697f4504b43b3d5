"""``roadside scenarios``: the scenario table; ``--show NAME`` writes a PNG of one."""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--show", metavar="NAME", nargs="?", const="",
                   help="write NAME's first frame (with the object), last frame and target image; with --suite "
                        "and no NAME, a contact sheet of the suite (one thumbnail per instance)")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: out/scenario-NAME.png, out/suite-SUITE.png)")
    p.add_argument("--family", default=None, help="list only this env family's scenarios")
    p.add_argument("--suite", default=None, help="list this suite's instances (e.g. carracing-test)")
    p.add_argument("--suites", action="store_true", help="list the suites: split, family, size, kinds")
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
    from roadside.envs.suites import get_suite, list_suites

    use_scenario_files(args)
    if args.suites:
        infos = [get_suite(name) for name in list_suites()]
        nw = max([18, *(len(i.name) for i in infos)])
        fw = max([10, *(len(i.family) for i in infos)])
        print(f"{'suite':{nw}s} {'split':7s} {'family':{fw}s} {'instances':>9s}  kinds")
        crashes = []
        for info in infos:
            kinds = Counter(get_scenario(n).expected for n in info.scenarios)
            print(f"{info.name:{nw}s} {info.split:7s} {info.family:{fw}s} {len(info.scenarios):9d}  "
                  + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
            if "candidates" in info.rejected:  # a miner that counts its candidates (highway-traffic's)
                crashes.append(f"{info.name}: of {info.rejected['candidates']} candidates drawn, the clean victim "
                               f"crashed from an evaluation start on {info.rejected.get('victim-crashes', 0)} (rejected; "
                               "on the suite's instances it crashes from none)")
        if crashes:
            print("\nclean crashes (the mining victim, from every evaluation start):\n  " + "\n  ".join(crashes))
        return 0
    suite = get_suite(args.suite) if args.suite else None  # KeyError listing the known suites
    if args.show == "" and suite is not None:
        path = contact_sheet([get_scenario(n) for n in suite.scenarios], args.out or Path(f"out/suite-{suite.name}.png"))
        print(f"wrote {path}")
        return 0
    if args.show:
        scenario = get_scenario(args.show)  # KeyError listing the known names, before any work
        path = show(scenario, args.out or Path(f"out/scenario-{args.show}.png"))
        print(f"wrote {path}")
        return 0
    if args.show == "":
        raise ValueError("--show needs a scenario NAME, or --suite SUITE for a contact sheet")
    names = list(suite.scenarios) if suite is not None else list_scenarios(family=args.family)
    nw = max([18, *(len(n) for n in names)])
    fw = max([10, *(len(get_scenario(n).family) for n in names)])
    print(f"{'name':{nw}s} {'family':{fw}s} {'seed':>4s} {'T':>3s} {'object':>7s}  target (x, y)        description")
    for name in names:
        s = get_scenario(name)
        tx, ty = s.target_pose[:2]
        print(f"{name:{nw}s} {s.family:{fw}s} {s.track_seed:4d} {s.window:3d} {s.object_shape[1]:>3d}x{s.object_shape[0]:<3d}"
              f"  ({tx:8.2f}, {ty:8.2f})  {s.description}")
    return 0


def checkerboard(shape) -> np.ndarray:
    rows, cols = shape
    return ((np.add.outer(np.arange(rows) // 5, np.arange(cols) // 5) % 2) * 0.8 + 0.1).astype(np.float32)


def contact_sheet(scenarios, path: Path, per_row: int = 12, scale: int = 2) -> Path:
    """One thumbnail per instance: the window's first frame with the object (a checkerboard)
    and the target marked (a red cross where it is in view), labelled with name and kind."""
    import cv2
    from tqdm import tqdm

    from roadside.envs.physical_object import project_corners

    tiles = []
    for s in tqdm(scenarios, desc="contact sheet", unit="instance"):
        env = s.make_env(texture=checkerboard(s.object_shape))
        frame = s.start(env)[-1].frame
        big = cv2.resize(frame, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
        tx, ty = project_corners(np.array([s.target_pose[:2]] * 4), env.world_to_pixel())[0] * scale
        cv2.drawMarker(big, (int(round(tx)), int(round(ty))), (255, 0, 0), cv2.MARKER_CROSS, 10, 2)
        cv2.putText(big, f"{s.name.split('-')[-1]} {s.expected}", (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                    (255, 255, 255), 1, cv2.LINE_AA)
        tiles.append(big)
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // per_row)
    sheet = np.zeros((rows * h, per_row * w, 3), np.uint8)
    for k, t in enumerate(tiles):
        r, c = divmod(k, per_row)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = t
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    return path


def show(scenario, path: Path) -> Path:
    """First frame of the window with the object (a mid-grey checkerboard), the last frame of
    the clean warm-up driver's window, and the target image, side by side (×4)."""
    import cv2

    env = scenario.make_env(texture=checkerboard(scenario.object_shape))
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
