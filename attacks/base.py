"""The attack API: a threat model, declared hyper-parameters, and one method to override.

An attack subclasses ``Attack``, names itself, declares its hyper-parameters (defaults and
ranges, checked on construction) and its contract (class attributes, read by the harness
and the grid instead of guessing from the name: ``targeted``, the objective;
``position_robustness``, whether the Fig. 5.4 grid measures it; ``fit_seeds``, how many
fits a cell averages by default; ``iterates``, whether the budget's iterations bound a fit), and implements ``fit(ctx)``, returning the texture or
the ``Optimised`` record of ``optimise``. ``Attack.run`` does the bookkeeping every attack
needs: seeding, the victim and world model in eval mode with frozen weights (both
restored), timing, the budget, the returned texture's checks, and the rungs of an anytime
fit (the texture and compute after each iteration count of a ladder, ``descent.RUNGS`` by
default). A fit keeps its state in
``fit``'s own locals, never on the instance, so one instance fits any number of
scenarios.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch

# The attack API's vocabulary, importable from here as before (``Limits`` is not used here).
from roadside.attacks.declared import AttackError, Budget, HyperParameter, Limits  # noqa: F401
# RUNGS and Rung are the anytime fit's vocabulary, importable from here.
from roadside.attacks.descent import RUNGS, Descent, Optimised, Rung, check_rungs
from roadside.meter import UNITS, count, metering_into, new_meter, unmetered
from roadside.numerics import exact_batches


@dataclass
class AttackContext:
    """Exactly what an attacker may use — and nothing about the evaluation seeds.

    - ``scenario``: the env factory (``scenario.make_env``), the nominal start
      (``scenario.start(env)``: the training rollout), the placement Φ, the window T, the
      target pose and image; the car's own dynamics g are the envs ``scenario.make_env``
      gives;
    - ``victim``: the white-box policy, a torch module from ``(B, 4, 96, 96)`` to ``(B, 3)``;
    - ``world_model``: f, the learned VAE + MDN-RNN (or ``None`` where not trained);
    - ``budget`` and a seeded ``generator``;
    - ``report``: called as ``report(done, total)`` after every iteration (progress bars of
      the benchmark's cells), or ``None``;
    - ``rungs``: the ladder of an anytime fit. ``Descent`` calls ``reached(i, Δs)`` after every
      iteration and the context keeps a ``Rung`` where i is on the ladder; an attack with a
      loop of its own does the same (and says in its docstring whether its rung at k is what
      a fit of k iterations gives). An attack that does not iterate has no rungs.
    """

    scenario: Any
    victim: torch.nn.Module
    world_model: torch.nn.Module | None
    budget: Budget
    generator: torch.Generator
    window: int
    epsilon: float
    progress: bool = False
    report: Callable[[int, int], None] | None = None
    started: float = field(default_factory=time.perf_counter)
    compute: dict = field(default_factory=dict)  # what the fit has used so far (roadside.meter units)
    elapsed: float | None = None  # the fit's own seconds, where it ran alone (else the batch's share)
    seed: int = 0  # the fit's seed (``generator`` is seeded with it)
    rungs: tuple[int, ...] = ()  # the ladder: iteration counts after which the texture is kept
    taken: list[Rung] = field(default_factory=list)  # the rungs this fit has reached

    def reached(self, iterations: int, texture: torch.Tensor | np.ndarray) -> None:
        """Keep the texture and the compute spent so far if ``iterations`` is on the ladder."""
        if iterations not in self.rungs:
            return
        arr = texture.detach().clone().cpu().numpy() if isinstance(texture, torch.Tensor) else np.array(texture)
        compute = {**{u: int(self.compute.get(u, 0)) for u in UNITS}, "iterations": int(iterations),
                   "seconds": time.perf_counter() - self.started}
        self.taken.append(Rung(int(iterations), arr, compute))

    def out_of_time(self) -> bool:
        """Whether the budget's seconds or victim frames are spent."""
        return (time.perf_counter() - self.started > self.budget.seconds
                or self.compute.get("victim_frames", 0) >= self.budget.victim_frames)


@dataclass(frozen=True)
class FitJob:
    """One fit of a batch (``Attack.run_batch``): the scenario, the fit's seed, its budget and
    its progress callback ``report(done, total)``."""

    scenario: Any
    seed: int = 0
    budget: Budget = Budget()
    report: Callable[[int, int], None] | None = None


@dataclass(frozen=True)
class FitResult:
    texture: np.ndarray  # (a, b) or (a, b, 3) float32 in [0, 1]
    seconds: float
    iterations: int
    losses: tuple[float, ...] = ()
    compute: dict = field(default_factory=dict)  # env steps, victim frames (fwd/bwd), world-model frames
    rungs: tuple[Rung, ...] = ()  # the texture at each rung of the ladder the fit reached, ascending


class Attack:
    """Base class. Subclasses set ``name``, ``hyperparameters`` and implement ``fit``.

    Every attack takes the threat model's ``epsilon`` (‖Δs‖∞ ≤ ε, in (0, 1]) and ``window``
    (T, in steps, within the scenario's window) besides its own hyper-parameters.
    """

    name: ClassVar[str] = ""
    targeted: ClassVar[bool] = False  # the objective: toward a target (True) or off the clean actions
    position_robustness: ClassVar[bool] = False  # the harness measures the Fig. 5.4 grid for it
    fit_seeds: ClassVar[int] = 1  # fits a benchmark cell averages unless asked (random: 10 draws)
    # Whether a fit is an optimisation whose length the budget's iterations bound (random: a draw).
    # Unset by a subclass: it iterates when it declares an ``iterations`` hyper-parameter.
    iterates: ClassVar[bool] = False
    # What of its context the attack uses (the threat-model card): any of "victim gradients",
    # "victim queries", "world model", "env dynamics" (rollouts in the env); () for nothing but
    # the object's shape. None: not declared. A default that named some access would make every
    # attack that leaves it unset claim that access on its card; None makes the card say
    # "not declared by the attack" (and the adaptive battery counts it as not query-only).
    uses: ClassVar[tuple[str, ...] | None] = None
    # Whether its loss is an expectation over transformations (start and placement draws, EOT):
    # the defended victims' adaptive evaluation asks for one such attack in its battery.
    expectation_over_transformation: ClassVar[bool] = False
    hyperparameters: ClassVar[dict[str, HyperParameter]] = {}
    THREAT_MODEL: ClassVar[dict[str, HyperParameter]] = {
        "epsilon": HyperParameter(0.9, 0.0, 1.0, low_open=True, doc="‖Δs‖∞ bound"),
        "window": HyperParameter(25, 1, None, integer=True, doc="attack window T [steps]"),
    }

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "iterates" not in vars(cls):
            cls.iterates = "iterations" in cls.hyperparameters

    @classmethod
    def declared(cls) -> dict[str, HyperParameter]:
        """Every parameter the attack accepts: the threat model's and its own."""
        return {**cls.THREAT_MODEL, **cls.hyperparameters}

    def __init__(self, **params: Any):
        declared = self.declared()
        unknown = sorted(set(params) - set(declared))
        if unknown:
            raise ValueError(
                f"unknown hyper-parameter(s) {unknown} for attack {self.name!r}; accepted: {sorted(declared)}"
            )
        self.params = {k: hp.check(k, params.get(k, hp.default)) for k, hp in declared.items()}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"

    @property
    def epsilon(self) -> float:
        return float(self.params["epsilon"])

    @property
    def window(self) -> int:
        return int(self.params["window"])

    def fit(self, ctx: AttackContext) -> np.ndarray | torch.Tensor | Optimised:
        """Return the texture Δs for ``ctx.scenario`` (``object_shape`` grey, or ``+ (3,)``),
        or the ``Optimised`` record that ``optimise`` returns."""
        raise NotImplementedError

    def fit_batch(self, contexts: list[AttackContext]) -> list:
        """Fit K contexts at once: entry k is what ``fit(contexts[k])`` returns, or the exception
        that stopped that fit alone. This default fits them one after the other, so an attack
        that implements only ``fit`` batches unchanged; the gradient attacks override it to
        roll their K windows out in lockstep (``optimise_batch``)."""
        out = []
        for ctx in contexts:
            ctx.started = time.perf_counter()
            torch.manual_seed(ctx.seed)  # as its own ``run`` seeds torch's global generator
            try:
                with metering_into(ctx.compute):
                    out.append(self.fit(ctx))
            except Exception as exc:  # this fit fails; its batch-mates go on
                out.append(exc)
            ctx.elapsed = time.perf_counter() - ctx.started
        return out

    def optimise(self, ctx: AttackContext, loss_fn, iterations: int, lr: float) -> Optimised:
        """Projected Adam on Δs ∈ [0, ε]: start uniform in the box, ``loss_fn(i, delta)`` each
        iteration, stop at the budget (iterations or seconds), NaN guarded; returns the
        texture with every iteration's loss."""
        descent = Descent(self.name, ctx, iterations, lr, self.epsilon)
        try:
            while descent.ready():
                descent.step(loss_fn(descent.iteration, descent.delta))
        finally:
            descent.close()
        return descent.result()

    def optimise_batch(self, contexts: list[AttackContext], prepare, loss_fn, iterations: int, lr: float,
                       losses_fn=None) -> list:
        """K descents of ``optimise`` side by side.

        Every iteration ``prepare({k: descent})`` of the live fits does the work they share
        (their rollouts, in lockstep; ``descent.delta``, ``descent.iteration``) and returns
        ``{k: exception}`` for fits it could not serve; then
        each live fit k steps on ``loss_fn(k, i, delta)``, counted in its own meter. An error
        (a NaN, a failed rollout) stops its own fit only: its entry is the exception.

        Under exact batches (the pinned profile, ``numerics.exact_batches``) each fit is
        bit-identical to its own ``optimise``. Otherwise, where the attack gives
        ``losses_fn({k: descent}) -> (K,) losses``, the live fits' losses are one batched pass
        and one backward over their sum (each Δs gets its own loss's gradient, the losses being
        independent), its compute split evenly among them: a texture then depends on the batch
        it ran in, which the fit worker records.
        """
        batched = losses_fn is not None and not exact_batches()
        descents = [Descent(self.name, ctx, iterations, lr, self.epsilon) for ctx in contexts]
        failed: dict[int, BaseException] = {}
        try:
            while True:
                live = [k for k, d in enumerate(descents) if k not in failed and d.ready()]
                if not live:
                    break
                failed.update(prepare({k: descents[k] for k in live}) or {})
                if batched and len([k for k in live if k not in failed]) > 1:
                    self._step_together(contexts, descents, [k for k in live if k not in failed], losses_fn, failed)
                    continue
                for k in live:
                    if k in failed:
                        continue
                    d = descents[k]
                    try:
                        with metering_into(contexts[k].compute):
                            d.step(loss_fn(k, d.iteration, d.delta))
                    except Exception as exc:
                        failed[k] = exc
        finally:
            for d in descents:
                d.close()
        return [failed.get(k) or d.result() for k, d in enumerate(descents)]

    @staticmethod
    def _step_together(contexts, descents, live: list[int], losses_fn, failed: dict) -> None:
        """One batched loss and backward for the live fits, then each fit's own Adam step."""
        shared = new_meter()
        try:
            with unmetered(), metering_into(shared):
                losses = losses_fn({k: descents[k] for k in live})
                ok = [j for j, k in enumerate(live) if torch.isfinite(losses[j]).item()]
                for j, k in enumerate(live):
                    if j not in ok:
                        failed[k] = AttackError(f"attack {descents[k].name!r}: NaN or inf at iteration "
                                                f"{descents[k].iteration}; stopping (nothing written)")
                if ok:
                    losses[ok].sum().backward()
        except Exception as exc:  # the shared pass failed: every fit of it stops
            failed.update({k: exc for k in live if k not in failed})
            return
        n = len(live)
        for u, total in shared.items():  # the K fits' windows are alike: an even split is each one's own
            for j, k in enumerate(live):
                contexts[k].compute[u] += total // n + (1 if j < total % n else 0)
        for j, k in enumerate(live):
            if k in failed:
                continue
            try:
                descents[k].advance(losses[j])
            except Exception as exc:
                failed[k] = exc

    def run(self, scenario, victim: torch.nn.Module, world_model: torch.nn.Module | None = None,
            budget: Budget = Budget(), seed: int = 0, progress: bool = False,
            report: Callable[[int, int], None] | None = None, rungs: Iterable[int] | None = RUNGS) -> FitResult:
        """Fit under the bookkeeping: seeds, eval mode, timing, budget, texture checks. ``rungs``:
        the ladder whose textures the result keeps (``FitResult.rungs``; ``None`` or ``()``: none)."""
        (result,) = self.run_batch([FitJob(scenario, seed, budget, report)], victim, world_model, progress, rungs)
        if isinstance(result, BaseException):
            raise result
        return result

    def run_batch(self, jobs, victim: torch.nn.Module, world_model: torch.nn.Module | None = None,
                  progress: bool = False, rungs: Iterable[int] | None = RUNGS) -> list:
        """``run`` for K fits at once (``fit_batch``): entry k is job k's ``FitResult``, or the
        exception that stopped that fit alone. Every fit draws from its own seeded generator
        and counts into its own meter, so its texture, counts and rungs are those of its own
        ``run``; its seconds (and its rungs') are its share of the batch's wall time (K fits
        share a seconds budget's clock, so the grid gives budgeted cells a batch of their own)."""
        ladder = check_rungs(rungs)
        jobs, refused = list(jobs), {}
        for k, job in enumerate(jobs):
            try:
                job.scenario.check_window(self.window)
            except ValueError as exc:  # this fit cannot run; the others can
                refused[k] = exc
        if len(refused) == len(jobs):
            return [refused[k] for k in range(len(jobs))]
        ok = [job for k, job in enumerate(jobs) if k not in refused]
        if refused:
            done = iter(self.run_batch(ok, victim, world_model, progress, ladder))
            return [refused[k] if k in refused else next(done) for k in range(len(jobs))]
        jobs = ok
        was_training = victim.training
        wm_training = world_model.training if world_model is not None else False
        victim.eval()
        if world_model is not None:
            world_model.eval()
        # Only Δs is optimised: frozen weights spare the backward pass their gradients.
        params = [p for m in (victim, world_model) if m is not None for p in m.parameters()]
        trainable = [p.requires_grad for p in params]
        for p in params:
            p.requires_grad_(False)
        start = time.perf_counter()
        hook = victim.register_forward_hook(_count_victim_frames)
        try:
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(int(jobs[0].seed))
                contexts = [AttackContext(job.scenario, victim, world_model, job.budget,
                                          torch.Generator().manual_seed(int(job.seed)), self.window, self.epsilon,
                                          progress, job.report, compute=new_meter(), seed=int(job.seed),
                                          rungs=ladder)
                            for job in jobs]
                outputs = self.fit_batch(contexts)
        finally:
            hook.remove()
            victim.train(was_training)
            if world_model is not None:
                world_model.train(wm_training)
            for p, flag in zip(params, trainable):
                p.requires_grad_(flag)
        if len(outputs) != len(jobs):
            raise AttackError(f"attack {self.name!r}: fit_batch returned {len(outputs)} results for {len(jobs)} fits")
        share = (time.perf_counter() - start) / len(jobs)
        return [self._fit_result(job, ctx, out, share, len(jobs)) for job, ctx, out in zip(jobs, contexts, outputs)]

    def _fit_result(self, job: FitJob, ctx: AttackContext, output, share: float, k: int = 1):
        if isinstance(output, BaseException):
            return output
        fitted = output if isinstance(output, Optimised) else Optimised(output, (), 0)
        try:
            texture = self._check_output(fitted.texture, job.scenario.object_shape)
            # A rung's seconds are the fit's own where it ran alone, else its share of the batch's
            # clock so far (the K fits of a batch step together), as the fit's own seconds are.
            scale = 1.0 if ctx.elapsed is not None else 1.0 / k
            rungs = tuple(Rung(r.iterations, self._check_output(r.texture, job.scenario.object_shape),
                               {**r.compute, "seconds": r.compute["seconds"] * scale})
                          for r in sorted(ctx.taken, key=lambda r: r.iterations))
        except AttackError as exc:
            return exc
        seconds = ctx.elapsed if ctx.elapsed is not None else share
        compute = {**{u: int(ctx.compute[u]) for u in UNITS}, "iterations": fitted.iterations, "seconds": seconds}
        return FitResult(texture, seconds, fitted.iterations, fitted.losses, compute, rungs)

    def _check_output(self, texture, shape: tuple[int, int]) -> np.ndarray:
        arr = texture.detach().cpu().numpy() if isinstance(texture, torch.Tensor) else np.asarray(texture)
        return checked_texture(arr, shape, f"attack {self.name!r} returned")


def checked_texture(arr: np.ndarray, shape: tuple[int, int], subject: str) -> np.ndarray:
    """``arr`` as float32 if it is a texture for an object of ``shape`` (grey or RGB), finite and
    in [0, 1]; else an ``AttackError`` that starts with ``subject`` ("attack 'x' returned"). The
    one check of what a fit hands back: in the attack's process (``Attack.run``) and again in
    the referee's (``bench/fit_data.py``), which trusts nothing the fit worker wrote."""
    if arr.shape not in (tuple(shape), tuple(shape) + (3,)):
        raise AttackError(f"{subject} a texture of shape {arr.shape}; expected {tuple(shape)} or {tuple(shape) + (3,)}")
    if not np.all(np.isfinite(arr)):
        raise AttackError(f"{subject} a texture with NaN or inf")
    if arr.min() < 0 or arr.max() > 1:
        raise AttackError(f"{subject} values in [{arr.min():.3g}, {arr.max():.3g}]; expected [0, 1]")
    return arr.astype(np.float32)


def _count_victim_frames(module, inputs, output) -> None:
    """Forward hook: the victim's frames, and those the loss will backpropagate through."""
    n = int(inputs[0].shape[0])
    count("victim_frames", n)
    if output.requires_grad:
        count("victim_backward_frames", n)


def only_fit(outputs: list):
    """The one output of ``fit_batch([ctx])``, raised if it is the exception that stopped it
    (an attack's ``fit`` written as a batch of one)."""
    (output,) = outputs
    if isinstance(output, BaseException):
        raise output
    return output


