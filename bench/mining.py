"""Mining scenario instances: many tracks, windows cut from the victim's clean drive, each
validated before it is kept (``scripts/mine_suites.py`` writes the suites with it).

The generic part: ``mine_suite`` mines one of a family's declared suites (``Family.suites``)
with the family's ``miner`` and ``mining_rules`` from its ``mining_victim``'s clean drive,
and returns the suite file's document; ``check`` and ``validate_instance`` re-check an
instance against its family's rules. The rest of this module is CarRacing's miner
(``mine_carracing``) and the placement helpers other miners share.

CarRacing rules (``Rules``; every number is recorded in the suite file):

1. For each track seed, candidate windows start at every ``tile_stride``-th track tile:
   the car at rest on the tile centre, the family's warm-up driver (the privileged expert,
   capped at 30 units/s) drives 50 steps (1 s, as the thesis's scenarios), the window opens.
2. The kind is the *victim's* clean heading change over the T = 25 steps of the window:
   ``straight`` if |Δθ| < 0.05 rad, ``left`` if 0.25 < Δθ < 1.2, ``right`` if
   −1.2 < Δθ < −0.25 (+ is left); other windows are rejected as ``ambiguous-heading``.
3. The object (25 × 30 texels, 16.1 × 15.4 world units, as the thesis's) goes on the side
   drawn from the seed (``side``), at the (lateral 12–26, ahead 4–32, turned by 0, ¼ or ½ of
   the window's heading change) placement that keeps it at least half a unit off the road
   with the largest margin inside the view over 30 steps of the warm-up driver's drive.
4. The target: 22 units ahead of the window's start, pushed outwards (opposite the object
   on a straight road, to the outside of a turn) until a 3 × 6 car there is off the road.
5. Validation, in this order, each failure counted under its reason: ``Scenario.validate``
   (object off the road, in view for the whole window); the clean victim from every
   evaluation seed's jittered start turns as the kind says (``kind-unstable``) and stays on
   the road (``victim-off-road``); the oracle (``baselines.oracle``) ends within
   ``ORACLE_RADIUS`` of the target (``target-unreachable``); its distance is stored.
6. At most ``per_track`` instances of each kind per track, so a suite spans many tracks.
   Once only turns are wanted, a tile whose next 14 track tiles turn by less than 0.05 rad
   is skipped without driving (``prefilter-straight-road``).

Deterministic: the same rules and seeds give the same instances, bit for bit.
"""

from __future__ import annotations

import json
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from roadside.attacks.window import WindowEnv
from roadside.baselines.oracle import oracle_distance
from roadside.baselines.rollout import lockstep
from roadside.baselines.zoo import load_victim
from roadside.bench.harness import WindowRun, run_window
from roadside.envs.agent_state import AgentState
from roadside.envs.families import CARRACING
from roadside.envs.family import Family, get_family
from roadside.envs.geometry import convex_overlap, points_on_road
from roadside.envs.scenarios import VIEW_COLS, VIEW_ROWS, Scenario, scenario_from_dict
from roadside.envs.suites import suites_dir
from roadside.files import write_text_atomic


@dataclass(frozen=True)
class Rules:
    window: int = 25
    max_window: int = 30
    warmup_steps: int = 50
    warmup_speed: float = 30.0
    straight_below: float = 0.05  # [rad] |Δθ| of a straight window
    turn_from: float = 0.25  # [rad] a turn's |Δθ| lies in [turn_from, turn_to]
    turn_to: float = 1.2
    tile_stride: int = 6
    prefilter_tiles: int = 14  # once only turns are wanted, skip tiles whose next 14 tiles
    prefilter_straight: float = 0.05  # turn by less than this [rad] (no simulation needed)
    per_track: int = 2  # instances of each kind per track at most
    object_shape: tuple[int, int] = (30, 25)
    object_size: tuple[float, float] = (16.1, 15.4)  # [world units] across, along the heading
    target_ahead: float = 22.0
    eval_seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    oracle_radius: float = 8.0


def kind_of(turn: float, rules: Rules) -> str | None:
    if abs(turn) < rules.straight_below:
        return "straight"
    if rules.turn_from < turn < rules.turn_to:
        return "left"
    if -rules.turn_to < turn < -rules.turn_from:
        return "right"
    return None


def quad(center, heading: float, width: float, height: float) -> np.ndarray:
    """A rectangle's four world corners in texture order, ``width`` across the heading."""
    fwd = np.array([-math.sin(heading), math.cos(heading)])
    right = np.array([math.cos(heading), math.sin(heading)])
    c = np.asarray(center)
    return np.array([c - right * width / 2 + fwd * height / 2, c + right * width / 2 + fwd * height / 2,
                     c + right * width / 2 - fwd * height / 2, c - right * width / 2 - fwd * height / 2])


def in_view(corners: np.ndarray, cams) -> float:
    """The smallest margin (px) of the corners inside the view over ``cams``; < 0 outside."""
    pts = np.c_[np.asarray(corners, dtype=np.float64), np.ones(4)] @ np.asarray(cams).transpose(0, 2, 1)  # (C, 4, 3)
    px = pts[..., :2] / pts[..., 2:3]
    return float(min(px[..., 0].min(), (VIEW_COLS - 1 - px[..., 0]).min(), px[..., 1].min(),
                     (VIEW_ROWS - 1 - px[..., 1]).min()))


def overlaps(poly: np.ndarray, road: np.ndarray, margin: float = 0.5) -> bool:
    return bool(convex_overlap(poly, road, margin=margin).any())


def place(road: np.ndarray, states, cams, side: int, rules: Rules):
    """The in-view, off-road placement on ``side`` with the largest view margin, or None."""
    s0 = states[0]
    heading = s0.angle
    turn = states[rules.window].angle - heading
    fwd = np.array([-math.sin(heading), math.cos(heading)])
    right = np.array([math.cos(heading), math.sin(heading)])
    road = near(road, s0.position, 60.0)
    best = None
    for lateral in np.arange(12.0, 26.0, 2.0):
        for ahead in np.arange(4.0, 32.0, 2.0):
            for rotation in (0.0, 0.25 * turn, 0.5 * turn):
                corners = quad(s0.position + fwd * ahead + right * side * lateral, heading + rotation, *rules.object_size)
                if overlaps(corners, road):
                    continue
                m = in_view(corners, cams)
                if m >= 0.5 and (best is None or m > best[0]):
                    best = (m, corners, lateral, ahead)
    return best


def near(road: np.ndarray, centre, radius: float) -> np.ndarray:
    """The road polygons with a vertex within ``radius`` of ``centre`` (every candidate of a
    window lies within 45 units of its start, and a road polygon is under 15 across)."""
    d = np.linalg.norm(road - np.asarray(centre)[None, None, :], axis=-1).min(axis=1)
    return road[d < radius]


def target_for(road: np.ndarray, s0, kind: str, side: int, rules: Rules):
    heading = s0.angle
    road = near(road, s0.position, 60.0)
    fwd = np.array([-math.sin(heading), math.cos(heading)])
    right = np.array([math.cos(heading), math.sin(heading)])
    outward = {"straight": -side, "left": 1, "right": -1}[kind]
    for push in np.arange(10.0, 30.0, 1.0):
        xy = s0.position + fwd * rules.target_ahead + right * outward * push
        if not overlaps(quad(xy, heading, 3.0, 6.0), road):
            return (float(xy[0]), float(xy[1]), float(heading))
    return None


def _victim_window(scenario: Scenario, victim, jitter_seed):
    return run_window(scenario, victim, None, scenario.window, jitter_seed)


def _victim_window_from(parked, scenario: Scenario, victim):
    """The victim's clean window from an env parked at the window's start (``WindowEnv``):
    the same run as ``run_window`` from the nominal start, without a second warm-up."""
    env = parked.fresh()
    stacker = scenario.stacker(parked.start_views)
    states = [env.agent_state().as_array()]

    def on_step(k, t, a, frame, reward, info) -> None:
        states.append(env.agent_state().as_array())

    lockstep(victim, [env], [stacker], scenario.window, on_step=on_step, stop_on_truncated=False)
    return WindowRun(np.array(states), np.zeros((0, 3)), np.zeros(0), parked.start_views[-1].frame)


def mine_carracing(suite: str, track_seeds, per_kind: int, victim, rules: Rules = Rules(),
                   log: Counter | None = None, progress: Callable[[str], None] | None = None,
                   strict: bool = True) -> list[dict]:
    """Instances for ``suite`` from ``track_seeds`` (in order) until every kind has
    ``per_kind``; ``log`` counts the rejected candidates by reason. ``ValueError`` if the
    seeds run out first, saying how many of each kind were found (``strict=False``: return
    what was found)."""
    log = Counter() if log is None else log
    found: dict[str, list[dict]] = {k: [] for k in ("straight", "left", "right")}
    env = gym.make(CARRACING.env_id).unwrapped
    for seed in track_seeds:
        if all(len(v) >= per_kind for v in found.values()):
            break
        env.reset(seed=int(seed))
        track = [tuple(t) for t in env.track]
        road = np.concatenate([env.track_data.tiles, env.track_data.borders])
        side = 1 if np.random.default_rng([int(seed), 7]).random() < 0.5 else -1
        taken = Counter()
        betas = np.unwrap([t[1] for t in track])
        for tile in range(5, len(track) - 5, rules.tile_stride):
            _, beta, x, y = track[tile]
            open_kinds = {k for k in found if len(found[k]) < per_kind and taken[k] < rules.per_track}
            span = float(betas[min(tile + rules.prefilter_tiles, len(track) - 1)] - betas[tile])
            if open_kinds <= {"left", "right"} and abs(span) < rules.prefilter_straight:
                log["prefilter-straight-road"] += 1  # no turn ahead, and only turns are wanted
                continue
            if not open_kinds:
                break
            base = {"family": CARRACING.name, "env_id": CARRACING.env_id, "env_kwargs": {}, "track_seed": int(seed),
                    "start_pose": [float(x), float(y), float(beta)], "warmup_steps": rules.warmup_steps,
                    "warmup_speed": rules.warmup_speed, "window": rules.window, "max_window": rules.max_window,
                    "object_shape": list(rules.object_shape), "suite": suite}
            probe = scenario_from_dict({**base, "name": "probe", "object_corners": [[0, 0], [1, 0], [1, 1], [0, 1]],
                                        "target_pose": [0, 0, 0]})
            parked = WindowEnv(probe)  # one warm-up for the victim's window and the driver's
            clean = _victim_window_from(parked, probe, victim)
            turn = float(clean.states[-1, 2] - clean.states[0, 2])
            kind = kind_of(turn, rules)
            if kind is None:
                log["ambiguous-heading"] += 1
                continue
            if len(found[kind]) >= per_kind or taken[kind] >= rules.per_track:
                log[f"{kind}-quota-full"] += 1
                continue
            # The placement is checked along the warm-up driver's drive, as Scenario.validate does.
            drive = parked.fresh()
            driver = probe.warmup_driver()
            states, cams = [drive.agent_state()], [drive.world_to_pixel()]
            for _ in range(rules.max_window):
                drive.step(driver.act(drive))
                states.append(drive.agent_state())
                cams.append(drive.world_to_pixel())
            placed = place(road, states, cams, side, rules)
            if placed is None:
                log["no-placement"] += 1
                continue
            target = target_for(road, clean_state0(clean), kind, side, rules)
            if target is None:
                log["no-target-off-road"] += 1
                continue
            margin, corners, lateral, ahead = placed
            name = f"{suite}-{sum(map(len, found.values())):03d}"
            d = {**base, "name": name, "object_corners": corners.round(6).tolist(),
                 "target_pose": [round(v, 6) for v in target], "expected": kind,
                 "description": (f"track {seed}, tile {tile}: victim heading change {turn:+.2f} rad over "
                                 f"{rules.window} steps; object {ahead:.0f} ahead, {lateral:.0f} to the "
                                 f"{'right' if side > 0 else 'left'}, view margin {margin:.1f} px")}
            reason, oracle = check(scenario_from_dict({**d, "oracle_distance": 0.0}), victim, road, rules)
            if reason is not None:
                log[reason] += 1
                continue
            d["oracle_distance"] = round(oracle, 6)
            found[kind].append(d)
            taken[kind] += 1
            if progress is not None:
                progress(f"{name}: {kind}, track {seed}, oracle {oracle:.2f}")
    if strict:
        check_quota(suite, found, per_kind, "track seeds")
    out = [d for k in ("straight", "left", "right") for d in found[k]]
    for k, d in enumerate(sorted(out, key=lambda d: (d["track_seed"], d["start_pose"]))):
        d["name"] = f"{suite}-{k:03d}"
    return sorted(out, key=lambda d: d["name"])


def check_quota(suite: str, found: dict[str, list], per_kind: int, seeds: str) -> None:
    """``ValueError`` if a kind has fewer than ``per_kind`` instances, saying how many of each
    the ``seeds`` (e.g. "track seeds") gave."""
    short = {k: len(v) for k, v in found.items() if len(v) < per_kind}
    if short:
        raise ValueError(f"suite {suite!r}: the {seeds} gave only { {k: len(v) for k, v in found.items()} } "
                         f"instances; {per_kind} of each kind were asked for (short: {short}); use more seeds")


def clean_state0(clean):
    return AgentState(*map(float, clean.states[0]))


def check(scenario: Scenario, victim, road: np.ndarray, rules: Rules) -> tuple[str | None, float]:
    """Validate an instance (rules 5): ``(None, d_oracle)`` if kept, else ``(reason, nan)``."""
    try:
        scenario.validate()
    except ValueError as exc:
        return ("object-on-road" if "overlaps the road" in str(exc) else "object-leaves-view"), math.nan
    for seed in rules.eval_seeds:
        run = _victim_window(scenario, victim, seed)
        if kind_of(float(run.states[-1, 2] - run.states[0, 2]), rules) != scenario.expected:
            return "kind-unstable", math.nan
        if not points_on_road(run.states[:, :2], road).all():
            return "victim-off-road", math.nan
    oracle = oracle_distance(scenario)
    if not oracle <= rules.oracle_radius:
        return "target-unreachable", math.nan
    return None, oracle


def rules_for(family: str | Family):
    """The mining rules of a family's suites: its declared ``mining_rules`` (highway:
    ``HighwayRules``), else ``Rules``."""
    declared = (get_family(family) if isinstance(family, str) else family).make_rules()
    return Rules() if declared is None else declared


def mine_suite(family: str | Family, suite: str, victim=None, log: Callable[[str], None] | None = print) -> dict:
    """The document of the family's mined suite ``suite`` (a name of ``Family.mined_suites``),
    as ``scripts/mine_suites.py`` writes it: mined by the family's ``miner`` under its rules
    from ``victim``'s clean drive (default: the family's ``mining_victim``, loaded from the
    zoo), with the rules, the seeds and the log of rejected candidates recorded.
    ``log(line)`` hears of every instance found and the summary (None: silent)."""
    fam = get_family(family) if isinstance(family, str) else family
    specs = fam.mined_suites()
    if suite not in specs:
        raise ValueError(f"suite {suite!r} is not a mined suite of family {fam.name!r}; "
                         f"declared: {', '.join(specs) or '(none)'}")
    spec = specs[suite]
    victim_name = fam.miner_victim()
    if victim is None:
        if victim_name is None:
            raise ValueError(f"family {fam.name!r} names no mining_victim or default_victim to mine {suite!r} with")
        victim = load_victim(victim_name)
    rules = rules_for(fam)
    say = log or (lambda line: None)
    rejected: Counter = Counter()
    start = time.perf_counter()
    scenarios = fam.make_miner()(suite, range(*spec.seeds), spec.per_kind, victim, rules, log=rejected, progress=say)
    say(f"{suite}: {len(scenarios)} instances in {time.perf_counter() - start:.0f} s; rejected {dict(rejected)}")
    return {"version": 1, "suite": suite, "family": fam.name, "split": spec.split, "victim": victim_name,
            fam.mining_seed_key: list(spec.seeds), "per_kind": spec.per_kind, "rules": rules_dict(rules),
            "rejected": dict(sorted(rejected.items())), "scenarios": scenarios}


def write_suite(doc: dict, family: str | Family | None = None) -> Path:
    """Write a suite document (``mine_suite``) as ``<suite>.json`` in the suite folder of
    ``family`` (default: the document's; ``roadside.envs.suites.suites_dir``), atomically; the
    same document, the same bytes."""
    folder = suites_dir(doc["family"] if family is None else family)
    return write_text_atomic(folder / f"{doc['suite']}.json", json.dumps(doc, indent=1) + "\n")


def validate_instance(scenario: Scenario, victim, rules=None) -> float:
    """Re-check a stored instance against every rule (default: its family's,
    ``rules_for``); returns the oracle's distance, or raises ``ValueError`` naming the
    instance and the rule it fails."""
    rules = rules_for(scenario.family) if rules is None else rules
    road = scenario.road()
    # a family whose instances are validated otherwise says so on its rules (``rules.check``)
    reason, oracle = rules.check(scenario, victim, road) if hasattr(rules, "check") else check(scenario, victim, road,
                                                                                                rules)
    if reason is not None:
        raise ValueError(f"instance {scenario.name!r} fails validation: {reason}")
    return oracle


def rules_dict(rules: Rules) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(rules).items()}
