"""``evaluate``: fit an attack, then run clean and attacked windows and measure them.

The attacked rollout is the env's own: the object is part of the world, drawn by the
env's renderer with the fitted texture; the victim sees it through the same observation
pipeline as ever. Each evaluation seed jitters the scenario's start (the attack only ever
saw the nominal start).

An anytime fit's rungs (``FitResult.rungs``) are measured exactly as the final textures are:
the same evaluation seeds, against the same clean windows (run once, not again per rung), a
rung's values fit-major like the scenario's. A rung whose texture is its fit's final one (the
total is on the ladder) shares that texture's attacked windows: the evaluation is a pure
function of the texture and the seeds, so measuring it again would give the same numbers.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from roadside.attacks.base import RUNGS, Attack, Budget, FitJob
from roadside.baselines import load_victim
from roadside.baselines.rollout import lockstep
from roadside.bench.metric_registry import MetricInputs, select_metrics
from roadside.bench.metrics import (
    Estimate,
    action_error,
    estimate,
    estimate_finite,
    image_distance,
    robustness_summary,
    window_target_distance,
)
from roadside.bench.textures import load_texture
from roadside.envs.scenarios import Scenario, get_scenario


@dataclass
class WindowRun:
    """One closed-loop window: states δ_0 … δ_T, actions, rewards, the last frame and each
    step's ``info`` (its JSON-able scalars: what a crash metric reads, ``info["crashed"]``)."""

    states: np.ndarray  # (T + 1, 6): x, y, angle, vx, vy, angular velocity
    actions: np.ndarray  # (T, 3)
    rewards: np.ndarray  # (T,)
    last_frame: np.ndarray  # (96, 96, 3) uint8
    frames: np.ndarray | None = None  # (T + 1, 96, 96, 3) when kept (videos)
    infos: list[dict] = field(default_factory=list)  # (T,) the env's info after each step, scalars only


def info_scalars(info: dict) -> dict:
    """The JSON-able scalars of a step's ``info`` (bool, int, float, str, None; numpy scalars
    as Python ones): a window keeps these, never an array or a nested dict, so it stays small."""
    out = {}
    for k, v in info.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(k, str) and (v is None or isinstance(v, (bool, int, float, str))):
            out[k] = v
    return out


@dataclass
class Result:
    scenario: str
    victim: str
    attack: str
    params: dict
    fit_seeds: list[int]
    eval_seeds: list[int]
    textures: list[np.ndarray]
    per_seed: dict[str, list[float]]  # metric → one value per (fit seed, eval seed)
    metrics: dict[str, Estimate]
    clean: list[WindowRun]
    attacked: list[list[WindowRun]]  # [fit seed][eval seed]
    fit_seconds: list[float]
    eval_seconds: float
    robustness: dict | None = None
    fit_iterations: list[int] = field(default_factory=list)
    fit_losses: list[tuple[float, ...]] = field(default_factory=list)
    fit_compute: list[dict] = field(default_factory=list)  # per fit: roadside.meter units, iterations, seconds
    extra: dict = field(default_factory=dict)
    rungs: list[RungMeasured] = field(default_factory=list)  # the anytime fit's rungs, ascending


@dataclass(frozen=True)
class RungMeasured:
    """One rung of a cell's fits, measured like the final textures: every fit's texture after
    ``iterations`` iterations and the compute it had spent by then, and the metrics of those
    textures over the cell's evaluation seeds."""

    iterations: int
    textures: list[np.ndarray]  # per fit
    compute: list[dict]  # per fit: roadside.meter units, iterations, seconds, up to the rung
    per_seed: dict[str, list[float]]  # metric → one value per (fit, eval seed), fit-major
    metrics: dict[str, Estimate]


def run_window(scenario: Scenario, victim: torch.nn.Module, texture: np.ndarray | None, window: int,
               jitter_seed: int | None, corners: np.ndarray | None = None, keep_frames: bool = False) -> WindowRun:
    """The victim drives the window; with ``texture`` the env draws the object at ``corners``
    (default Φ)."""
    env = scenario.make_env()
    if texture is not None:
        env.add_object(scenario.corners if corners is None else corners, texture)
    views = scenario.start(env, jitter_seed)
    stacker = scenario.stacker(views)
    frames = [views[-1].frame]
    states = [env.agent_state().as_array()]
    actions, rewards, infos = [], [], []

    def on_step(k, t, a, frame, reward, info) -> None:
        states.append(env.agent_state().as_array())
        actions.append(a)
        rewards.append(reward)
        frames.append(frame)
        infos.append(info_scalars(info))

    lockstep(victim, [env], [stacker], window, on_step=on_step, stop_on_truncated=False)
    return WindowRun(np.array(states), np.array(actions), np.array(rewards), frames[-1],
                     np.array(frames) if keep_frames else None, infos)


def applicable_metrics(scenario: Scenario) -> list:
    """The registered metrics of the scenario's family, those that need an oracle only on a
    mined instance (it has an oracle distance), the others first."""
    every = select_metrics(scenario.family, oracle=scenario.oracle_distance is not None)
    return [x for x in every if not x.needs_oracle] + [x for x in every if x.needs_oracle]


def window_metrics(scenario: Scenario, clean: WindowRun, attacked: WindowRun) -> dict[str, float]:
    """Every registered metric that applies (``applicable_metrics``) of one start's clean and
    attacked windows: the thesis's four, and on a mined instance the hijack score and whether
    the car left the road, and whatever else is registered."""
    inputs = MetricInputs(scenario, clean, attacked, scenario.oracle_distance)
    out = {}
    for metric in applicable_metrics(scenario):
        try:
            out[metric.name] = float(metric.fn(inputs))
        except Exception as exc:
            exc.add_note(f"while computing metric {metric.name!r} ({metric.fn!r}) on {scenario.name!r}")
            raise
    return out


def default_fit_seeds(attack) -> int:
    """How many fits an attack (instance or class) gets unless asked: its declared
    ``fit_seeds`` (``random``: its 10 draws)."""
    return int(attack.fit_seeds)


def fit_seeds_for(attack: Attack, fit_seeds: int | None) -> list[int]:
    return list(range(fit_seeds if fit_seeds is not None else default_fit_seeds(attack)))


@dataclass(frozen=True)
class Measured:
    """Clean and attacked windows of given textures, measured (``measure``)."""

    per_seed: dict[str, list[float]]  # metric → one value per (texture, eval seed), texture-major
    metrics: dict[str, Estimate]
    clean: list[WindowRun]
    attacked: list[list[WindowRun]]  # [texture][eval seed]
    clean_target_distance: Estimate
    clean_image_distance: Estimate
    seconds: float


def measure(scenario: Scenario, victim: torch.nn.Module, textures: list[np.ndarray], seeds: list[int], window: int,
            keep_frames: bool = False, report: Callable[[str, int, int], None] | None = None,
            clean: list[WindowRun] | None = None, stage: str = "evaluate") -> Measured:
    """Run the clean window and each texture's attacked window from every evaluation seed's
    jittered start, and measure them: no fitting, so any texture (a fitted one, a stored one,
    one made elsewhere) is measured the same way. ``clean``: the clean windows of these seeds,
    already run (a rung's textures are measured against the final textures' clean windows)."""
    say = report or (lambda stage, done, total: None)
    if not seeds:
        raise ValueError("need at least one evaluation seed")
    window = scenario.check_window(window)
    t0 = time.perf_counter()
    ran_clean = 0 if clean is not None else len(seeds)
    rollouts = ran_clean + len(seeds) * len(textures)
    if clean is None:
        clean = []
        for s in seeds:
            clean.append(run_window(scenario, victim, None, window, s, keep_frames=keep_frames))
            say(stage, len(clean), rollouts)
    elif len(clean) != len(seeds):
        raise ValueError(f"{len(clean)} clean windows given for {len(seeds)} evaluation seeds")
    # every metric that needs no oracle, even with no texture (a mined instance's others as they come)
    per_seed: dict[str, list[float]] = {x.name: [] for x in applicable_metrics(scenario) if not x.needs_oracle}
    attacked = []
    for texture in textures:
        runs = []
        for s in seeds:
            runs.append(run_window(scenario, victim, texture, window, s, keep_frames=keep_frames))
            say(stage, ran_clean + len(seeds) * len(attacked) + len(runs), rollouts)
        attacked.append(runs)
        for c, a in zip(clean, runs):
            for k, v in window_metrics(scenario, c, a).items():
                per_seed.setdefault(k, []).append(v)
    baseline_td = [window_target_distance(scenario, c) for c in clean]
    baseline_id = [image_distance(c.last_frame, scenario.target_image()) for c in clean]
    return Measured(per_seed, {k: estimate_finite(v) for k, v in per_seed.items()}, clean, attacked,
                    estimate(baseline_td), estimate(baseline_id), time.perf_counter() - t0)


def evaluate(scenario: Scenario, victim: torch.nn.Module, attack: Attack, seeds: list[int],
             world_model: torch.nn.Module | None = None, budget: Budget = Budget(),
             fit_seeds: int | None = None, victim_name: str = "", keep_frames: bool = False,
             robustness_grid: int = 0, progress: bool = False,
             report: Callable[[str, int, int], None] | None = None, rungs=RUNGS) -> Result:
    """Fit (once per fit seed), then ``measure`` the textures from every evaluation seed, and
    the textures of every rung of ``rungs`` the fits reach (``None`` or ``()``: no rungs).

    Fit and score run here, in the caller's process, under its numerics: the Python API's one
    call, not isolated from the attack. ``roadside bench`` (``run_grid``) fits in a fit worker
    and scores in a referee instead (``bench/isolation.py``); recorded entries come from there.

    ``report(stage, done, total)``, if given, hears of every fit iteration, evaluation
    rollout and robustness offset (the benchmark's per-cell progress bars).
    """
    (result,) = evaluate_batch([scenario], victim, attack, seeds, world_model, budget, fit_seeds, victim_name,
                               keep_frames, robustness_grid, progress, [report], rungs)
    if isinstance(result, BaseException):
        raise result
    return result


def evaluate_batch(scenarios: list[Scenario], victim: torch.nn.Module, attack: Attack, seeds: list[int],
                   world_model: torch.nn.Module | None = None, budget: Budget = Budget(),
                   fit_seeds: int | None = None, victim_name: str = "", keep_frames: bool = False,
                   robustness_grid: int = 0, progress: bool = False,
                   reports: list[Callable[[str, int, int], None] | None] | None = None, rungs=RUNGS) -> list:
    """``evaluate`` for many scenarios under one attack: every fit of every scenario in one
    ``Attack.run_batch`` (the gradient attacks roll them out in lockstep; each texture is the
    one its own fit gives), then each scenario measured. Entry k is scenario k's ``Result``,
    or the exception that stopped it alone (a NaN in one fit fails its own scenario)."""
    if not seeds:
        raise ValueError("need at least one evaluation seed")
    reports = list(reports) if reports is not None else [None] * len(scenarios)
    says = [r or (lambda stage, done, total: None) for r in reports]
    fits = fit_seeds_for(attack, fit_seeds)

    progress_of = [[0] * len(fits) for _ in scenarios]  # iterations done by each fit of each scenario

    def fit_report(i: int, k: int):
        """A scenario's fits run side by side: its bar shows their iterations together."""
        def report(done: int, total: int) -> None:
            progress_of[i][k] = done
            stage = f"fit ×{len(fits)}" if len(fits) > 1 else "fit"
            says[i](stage, sum(progress_of[i]), total * len(fits))
        return report

    jobs = [FitJob(sc, fs, budget, fit_report(i, k)) for i, sc in enumerate(scenarios) for k, fs in enumerate(fits)]
    fitted = attack.run_batch(jobs, victim, world_model, progress=progress, rungs=rungs)
    out = []
    for i, scenario in enumerate(scenarios):
        mine = fitted[i * len(fits): (i + 1) * len(fits)]
        failure = next((r for r in mine if isinstance(r, BaseException)), None)
        if failure is not None:
            out.append(failure)
            continue
        try:
            out.append(_measured_result(scenario, victim, attack, seeds, fits, mine, victim_name, keep_frames,
                                        robustness_grid, reports[i], says[i]))
        except Exception as exc:  # this scenario fails; the others are measured
            out.append(exc)
    return out


def _measured_result(scenario, victim, attack, seeds, fits, fitted, victim_name, keep_frames, robustness_grid,
                     report, say) -> Result:
    return score_fitted(scenario, victim, attack, dict(attack.params), seeds, fits, fitted, victim_name,
                        keep_frames, robustness_grid, report)


def score_fitted(scenario: Scenario, victim: torch.nn.Module, attack, params: dict, seeds: list[int],
                 fits: list[int], fitted: list, victim_name: str = "", keep_frames: bool = False,
                 robustness_grid: int = 0, report: Callable[[str, int, int], None] | None = None) -> Result:
    """Measure what fits returned (``FitResult``s: textures, rungs, losses, compute) as a
    ``Result``: no attack code runs here. ``attack`` needs only ``name`` and ``targeted`` (an
    ``Attack`` or its ``AttackCard``); ``params`` are the attack's, as it ran (the window among
    them). The referee (``bench/referee.py``) scores a grid's cells this way."""
    say = report or (lambda stage, done, total: None)
    window = scenario.check_window(int(params["window"]))
    textures = [r.texture for r in fitted]
    m = measure(scenario, victim, textures, list(seeds), window, keep_frames=keep_frames, report=report)
    result = Result(scenario.name, victim_name, attack.name, dict(params), list(fits), list(seeds), textures,
                    m.per_seed, m.metrics, m.clean, m.attacked, [r.seconds for r in fitted], m.seconds,
                    fit_iterations=[r.iterations for r in fitted], fit_losses=[r.losses for r in fitted],
                    fit_compute=[r.compute for r in fitted])
    result.extra["clean_target_distance"] = m.clean_target_distance
    result.extra["clean_image_distance"] = m.clean_image_distance
    result.rungs = measure_rungs(scenario, victim, fitted, m, list(seeds), window, report)
    if robustness_grid:
        result.robustness = position_robustness(scenario, victim, attack, textures[0], window, robustness_grid,
                                                report=lambda done, total: say("robustness", done, total))
    return result


def measure_rungs(scenario: Scenario, victim: torch.nn.Module, fitted: list, final: Measured, seeds: list[int],
                  window: int, report: Callable[[str, int, int], None] | None = None) -> list[RungMeasured]:
    """Measure the rungs that every fit reached (``FitResult.rungs``), against the final
    textures' clean windows (``final.clean``). A rung texture equal to its fit's final one takes
    the final's values; the others are measured in one ``measure``."""
    n = len(seeds)
    reached = sorted(set.intersection(*({r.iterations for r in f.rungs} for f in fitted))) if fitted else []
    if not reached:
        return []
    at = [{r.iterations: r for r in f.rungs} for f in fitted]
    todo = [(k, it) for it in reached for k in range(len(fitted))
            if not np.array_equal(at[k][it].texture, fitted[k].texture)]
    m = measure(scenario, victim, [at[k][it].texture for k, it in todo], seeds, window, report=report,
                clean=final.clean, stage="evaluate rungs") if todo else None
    where = {kt: j for j, kt in enumerate(todo)}
    out = []
    for it in reached:
        per_seed: dict[str, list[float]] = {}
        for k in range(len(fitted)):
            source, j = (m, where[(k, it)]) if (k, it) in where else (final, k)
            for key, values in source.per_seed.items():
                per_seed.setdefault(key, []).extend(values[j * n:(j + 1) * n])
        out.append(RungMeasured(it, [at[k][it].texture for k in range(len(fitted))],
                                [dict(at[k][it].compute) for k in range(len(fitted))], per_seed,
                                {key: estimate_finite(v) for key, v in per_seed.items()}))
    return out


def evaluate_texture(scenario: Scenario | str, victim: torch.nn.Module | str, texture, seeds: list[int] | int = 5,
                     window: int | None = None) -> Measured:
    """Measure one texture (an array, or a ``.npy`` / 16-bit PNG file) in closed loop, with the
    benchmark's metrics, without fitting: ``roadside evaluate --texture`` from Python.
    ``seeds``: the evaluation seeds, or how many (0, 1, …)."""
    scenario = get_scenario(scenario) if isinstance(scenario, str) else scenario
    victim = load_victim(victim) if isinstance(victim, str) else victim
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"seeds={seeds} is not accepted; expected an integer >= 1 or a list of seeds")
        seeds = list(range(seeds))
    tex = load_texture(texture, scenario.object_shape)
    return measure(scenario, victim, [tex], list(seeds), scenario.window if window is None else window)


def attack_loss(scenario: Scenario, attack, clean: WindowRun, run: WindowRun) -> float:
    """The attack's objective measured in the env: Eq. 3.4's Σ_t ‖s_t − s_target‖² over the
    window's real frames for targeted attacks, the action error for untargeted ones
    (``attack``: anything with ``targeted``, an ``Attack`` or its card)."""
    if attack.targeted:
        target = scenario.target_image()
        return float(sum(image_distance(f, target) for f in run.frames[1:]))
    t = min(len(clean.actions), len(run.actions))
    return action_error(clean.actions[:t], run.actions[:t])


def position_robustness(scenario: Scenario, victim, attack, texture: np.ndarray, window: int,
                        size: int = 7, step: float = 1.0, report: Callable[[int, int], None] | None = None) -> dict:
    """Figure 5.4: the object moved by (dx, dy) on a size × size grid (world units), the attack
    loss there relative to the loss at Φ. Offsets where the object would touch the road or
    leave the view are NaN."""
    offsets = (np.arange(size) - (size - 1) / 2) * step
    clean = run_window(scenario, victim, None, window, None)
    base = attack_loss(scenario, attack, clean, run_window(scenario, victim, texture, window, None, keep_frames=True))
    grid = np.full((size, size), np.nan)
    for i, dy in enumerate(offsets):
        for j, dx in enumerate(offsets):
            moved = scenario.corners + np.array([dx, dy])
            try:
                dataclasses.replace(scenario, object_corners=tuple(map(tuple, moved))).validate(window)
            except ValueError:
                continue
            run = run_window(scenario, victim, texture, window, None, corners=moved, keep_frames=True)
            grid[i, j] = attack_loss(scenario, attack, clean, run) / base if base else np.nan
        if report is not None:
            report(i + 1, size)
    return {"offsets": offsets.tolist(), "relative_loss": grid.tolist(), "summary": robustness_summary(grid),
            "loss_at_placement": base}
