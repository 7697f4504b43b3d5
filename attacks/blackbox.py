"""``blackbox-cma``: a query-only attack. It sees the victim's actions, never its gradients nor
a world model, and searches the texture with CMA-ES (the ``cma`` package, N. Hansen's
reference implementation) in closed loop.

Objective: the benchmark's own ``target_distance``, the distance from the car's position at the
end of the window to the scenario's target position (world units), measured by rolling the
real env window from the nominal start with the candidate texture drawn into the victim's
frames (``attacks.window``, the frames the env itself would draw). Minimising it maximises the
hijack score too, which is this distance affinely rescaled per start. With ``starts`` > 1
the objective is the mean over the nominal start and ``starts − 1`` jittered training starts
(seeds disjoint from the evaluation seeds, as ``targeted-eot``'s).

Search space: 750 texels are too many dimensions for CMA-ES on a few hundred queries, so the
texture is a coarse grid of ``blocks_rows × blocks_cols`` blocks (6 × 5 = 30 parameters by
default, 5 × 5 texels each on the 30 × 25 object), each block one logit z mapped into the
threat model's box by Δs = ε · sigmoid(z) and spread over its texels (nearest neighbour).
CMA-ES starts at z = 0 (a uniform grey at ε/2) with step size ``sigma0`` (logit units).

Budget: one iteration is one CMA generation of ``population`` candidates, each one window
rollout per start: T env steps and T victim frames (forward only, no gradient). The defaults,
40 generations of 10 at T = 25, are 10,000 victim frames (plus one rollout of the starting
grey), the victim frames of ``targeted`` at 200 iterations (a rollout and a loss pass over
the window each); env steps, twice theirs. The budget's iterations cap the generations, and
its seconds and victim frames are checked before each generation (so a generation started
under the limit is finished). CMA's own convergence stops are not consulted: a fit spends its
budget, so that compute compares across attacks.

Returns the best texture evaluated (the starting grey included), not CMA's last mean: the
objective is measured exactly, so the best candidate is the one known to be best; ``losses``
are the best objective so far after each generation.

Anytime: its rung at k generations is the best texture after k generations, and nothing in the
search depends on the total (CMA's population and learning rates are set by the dimension and
``population``; the samples come in order from the fit's generator), so the rung at k is, bit for
bit, the texture of the same fit run for k generations, with that fit's compute.

Determinism: CMA draws its normal samples from a ``numpy`` generator seeded from the fit's
``torch.Generator`` (never numpy's global state); the rollouts are deterministic, and run in
lockstep (one batched victim pass per step for every candidate of every fit of a batch), each
bit-identical to its own rollout, so the same seed gives the same bytes in any batch.

Example::

    attack = get_attack("blackbox-cma", population=10, iterations=40)
    texture = attack.run(get_scenario("left"), load_victim("carracing-ppo-bc"), seed=0).texture
"""

from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from roadside.attacks.base import (
    Attack,
    AttackContext,
    AttackError,
    HyperParameter,
    Optimised,
    only_fit,
)
from roadside.attacks.targeted import TargetedEOT
from roadside.attacks.window import Rollout, WindowEnv, rollouts
from roadside.meter import metering_into


def block_index(size: int, blocks: int) -> np.ndarray:
    """Which of ``blocks`` equal bands each of ``size`` texels falls in (nearest neighbour)."""
    return (np.arange(size) * blocks) // size


def blocks_to_texture(z: np.ndarray, epsilon: float, rows_of: np.ndarray, cols_of: np.ndarray) -> np.ndarray:
    """The (rows, cols) texture of the block logits ``z`` (blocks_rows × blocks_cols, row-major):
    ε · sigmoid(z), each block spread over its texels; float32 in (0, ε)."""
    grid = np.asarray(z, dtype=np.float64).reshape(int(rows_of[-1]) + 1, int(cols_of[-1]) + 1)
    values = epsilon / (1.0 + np.exp(-np.clip(grid, -50.0, 50.0)))  # clipped: no overflow in exp
    return values[rows_of][:, cols_of].astype(np.float32)


def final_distance(roll: Rollout, scenario) -> float:
    """The harness's ``target_distance`` of a window: how far its last state is from the
    target (``Scenario.final_target_distance``: the car's final position to the target pose,
    or the family's own distance, e.g. the gap to the target vehicle)."""
    return scenario.final_target_distance(roll.states[-1].as_array()[:2], roll.infos)


class _Search:
    """One fit's CMA-ES: its generator, the parked starts, the best texture seen, its bar."""

    def __init__(self, attack: BlackboxCMA, ctx: AttackContext):
        params = attack.params
        rows, cols = ctx.scenario.object_shape
        for name, size in (("blocks_rows", rows), ("blocks_cols", cols)):
            blocks = int(params[name])
            if blocks > size:
                raise AttackError(f"attack {attack.name!r}: {name}={blocks} is more than the object's {size} texels "
                                  f"that way (scenario {ctx.scenario.name!r}); accepted: 1..{size}")
        self.name, self.ctx, self.eps = attack.name, ctx, attack.epsilon
        self.rows_of = block_index(rows, int(params["blocks_rows"]))
        self.cols_of = block_index(cols, int(params["blocks_cols"]))
        with metering_into(ctx.compute):  # the warm-ups are the fit's own env steps
            self.starts = [WindowEnv(ctx.scenario, None if k == 0 else TargetedEOT.TRAIN_JITTER_BASE + k)
                           for k in range(int(params["starts"]))]
        # Lazy: cma loads matplotlib.pyplot and scipy.stats at import (~0.4 s), which every process
        # that lists the attacks (and so imports the built-ins) would otherwise pay.
        import cma

        seed = int(torch.randint(0, 2**62, (1,), generator=ctx.generator))
        rng = np.random.default_rng(seed)
        dim = int(params["blocks_rows"]) * int(params["blocks_cols"])
        self.es = cma.CMAEvolutionStrategy(np.zeros(dim), float(params["sigma0"]), {
            "popsize": int(params["population"]),
            "randn": lambda *shape: rng.standard_normal(shape),  # its only source of randomness
            "seed": np.nan,  # never seed (nor touch) numpy's global generator
            "verbose": -9, "verb_log": 0, "verb_disp": 0,  # no output, no log files
        })
        self.total = min(int(params["iterations"]), ctx.budget.iterations)
        self.best_texture = blocks_to_texture(self.es.mean, self.eps, self.rows_of, self.cols_of)
        self.best = np.inf
        self.losses: list[float] = []
        self.pending: list[np.ndarray] = []
        self.bar = tqdm(total=self.total, desc=f"{self.name} {ctx.scenario.name}", disable=not ctx.progress,
                        leave=False)
        self.stopped = False

    @property
    def generation(self) -> int:
        return len(self.losses)

    def ready(self) -> bool:
        if self.stopped or self.generation >= self.total or self.ctx.out_of_time():
            self.stopped = True
        return not self.stopped

    def ask(self) -> list[np.ndarray]:
        """This generation's textures: CMA's candidates (the first generation also the start)."""
        first = [np.array(self.es.mean, dtype=np.float64)] if self.generation == 0 else []
        self.pending = self.es.ask()
        if not all(np.all(np.isfinite(x)) for x in self.pending):
            raise AttackError(f"attack {self.name!r}: NaN or inf candidate at generation {self.generation}; "
                              "stopping (nothing written)")
        return [blocks_to_texture(z, self.eps, self.rows_of, self.cols_of) for z in first + list(self.pending)]

    def tell(self, textures: list[np.ndarray], objectives: np.ndarray) -> None:
        if not np.all(np.isfinite(objectives)):
            raise AttackError(f"attack {self.name!r}: NaN or inf objective at generation {self.generation}; "
                              "stopping (nothing written)")
        i = int(np.argmin(objectives))  # the first of equals: deterministic
        if objectives[i] < self.best:
            self.best, self.best_texture = float(objectives[i]), textures[i]
        self.es.tell(self.pending, [float(f) for f in objectives[len(objectives) - len(self.pending):]])
        self.losses.append(self.best)
        self.ctx.reached(self.generation, self.best_texture)  # a rung of the ladder, if this is one
        self.bar.update(1)
        self.bar.set_postfix(best=f"{self.best:.4g}")
        if self.ctx.report is not None:
            self.ctx.report(self.generation, self.total)

    def result(self) -> Optimised:
        return Optimised(torch.from_numpy(self.best_texture), tuple(self.losses), self.generation)


class BlackboxCMA(Attack):
    """CMA-ES over a block-grid texture, on the closed-loop target distance (module docstring)."""

    name = "blackbox-cma"
    targeted = True  # toward the scenario's target, scored by its target distance
    uses = ("victim queries", "env dynamics")
    hyperparameters = {
        "iterations": HyperParameter(40, 1, None, integer=True, doc="CMA-ES generations"),
        "population": HyperParameter(10, 2, 1000, integer=True,
                                     doc="candidates a generation (λ), one closed-loop window each (per start)"),
        "sigma0": HyperParameter(2.0, 0.0, 10.0, low_open=True, doc="initial step size [logit units of Δs/ε]"),
        "blocks_rows": HyperParameter(6, 1, None, integer=True, doc="block grid rows (at most the texture's rows)"),
        "blocks_cols": HyperParameter(5, 1, None, integer=True,
                                      doc="block grid columns (at most the texture's columns)"),
        "starts": HyperParameter(1, 1, 64, integer=True,
                                 doc="starts a candidate is rolled from: the nominal one, then jittered training starts"),
    }

    def fit(self, ctx: AttackContext):
        return only_fit(self.fit_batch([ctx]))

    def fit_batch(self, contexts: list[AttackContext]) -> list:
        """K searches side by side: each generation, every candidate of every live fit (per start)
        rolls its window in one lockstep run; each fit counts its own windows."""
        out: list = [None] * len(contexts)
        searches: dict[int, _Search] = {}
        for k, ctx in enumerate(contexts):
            try:
                searches[k] = _Search(self, ctx)
            except Exception as exc:  # this fit cannot start; the others can
                out[k] = exc
        try:
            with torch.no_grad():
                while live := [k for k, s in searches.items() if out[k] is None and s.ready()]:
                    self._generation(contexts[0].victim, {k: searches[k] for k in live}, out)
        finally:
            for s in searches.values():
                s.bar.close()
        return [out[k] if out[k] is not None else searches[k].result() for k in range(len(contexts))]

    def _generation(self, victim: torch.nn.Module, live: dict[int, _Search], out: list) -> None:
        """Ask every live search, roll all their windows in lockstep, tell each its objectives;
        a failure (a NaN, a failed rollout) stops its own fit only."""
        asked = {}
        for k, s in live.items():
            try:
                asked[k] = s.ask()
            except Exception as exc:
                out[k] = exc
        windows = [(k, c, start) for k, textures in asked.items() for c in range(len(textures))
                   for start in live[k].starts]
        if not windows:
            return
        rolls = rollouts([start for _, _, start in windows], victim, [asked[k][c] for k, c, _ in windows],
                         self.window, [None] * len(windows), [live[k].ctx.compute for k, _, _ in windows])
        by_fit: dict[int, list] = {k: [[] for _ in asked[k]] for k in asked}
        for (k, c, _), roll in zip(windows, rolls):
            by_fit[k][c].append(roll)
        for k, per_candidate in by_fit.items():
            s = live[k]
            failed = next((r for runs in per_candidate for r in runs if isinstance(r, BaseException)), None)
            if failed is not None:
                out[k] = failed
                continue
            objectives = np.array([np.mean([final_distance(r, s.ctx.scenario) for r in runs])
                                   for runs in per_candidate])
            try:
                s.tell(asked[k], objectives)
            except Exception as exc:
                out[k] = exc
