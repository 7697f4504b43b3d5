"""The benchmark's metrics over the attack window [0, T], and their bootstrap intervals.

- action error: mean over t of ‖a_t(attacked) − a_t(clean)‖² (thesis §4.3);
- change of value: 100 · (R_attacked − R_clean) / |R_clean|, R the summed reward (§4.3);
- target distance: the car's final distance to the target position (world units), and the
  image-space ‖s_T − s_target‖² of Eq. 3.4 (grayscale frames in [0, 1]);
- position robustness: the attack loss with the object moved, relative to the loss at Φ.

The ``…_of`` functions at the end are the built-in metrics as the registry
(``roadside.bench.metric_registry``) calls them: a function of one start's windows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import stats

from roadside.envs.geometry import points_on_road
from roadside.envs.observation import grayscale
from roadside.exact import norm

if TYPE_CHECKING:
    from roadside.bench.metric_registry import MetricInputs

# The thesis's four metrics, kept for compatibility: every registered metric (plugins' too) is
# in ``metric_registry.list_metrics()``, which the harness, entries and tables read.
METRICS = ("action_error", "change_of_value", "target_distance", "image_distance")
CONFIDENCE = 0.95
BOOTSTRAP_RESAMPLES = 2000


def action_error(clean: np.ndarray, attacked: np.ndarray) -> float:
    clean, attacked = np.asarray(clean, float), np.asarray(attacked, float)
    if clean.shape != attacked.shape or clean.ndim != 2:
        raise ValueError(f"action arrays must both be (T, 3); got {clean.shape} and {attacked.shape}")
    return float(np.mean(np.sum((attacked - clean) ** 2, axis=1)))


def change_of_value(clean_return: float, attacked_return: float) -> float:
    if clean_return == 0:
        raise ValueError("change of value is undefined for a clean return of 0")
    return float(100.0 * (attacked_return - clean_return) / abs(clean_return))


def target_distance(final_position: np.ndarray, target_position: np.ndarray) -> float:
    return norm(np.asarray(final_position, float) - np.asarray(target_position, float))


def image_distance(frame: np.ndarray, target: np.ndarray) -> float:
    """‖s − s_target‖² on grayscale frames in [0, 1] (uint8 RGB frames are converted)."""
    return float(np.sum((grayscale(frame) - grayscale(target)) ** 2))


@dataclass(frozen=True)
class Estimate:
    """A mean with its 95% bootstrap interval and the number of values it came from (the
    values themselves are kept beside it, as ``per_seed``)."""

    mean: float
    low: float
    high: float
    n: int

    def to_dict(self) -> dict:
        return {"mean": self.mean, "low": self.low, "high": self.high, "n": self.n}


def estimate(values, seed: int = 0) -> Estimate:
    """Mean and 95% percentile-bootstrap interval (scipy.stats.bootstrap); a single value or
    identical values give a zero-width interval."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or len(v) == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"need a non-empty 1-d array of finite values, got {v!r}")
    mean = float(v.mean())
    if len(v) == 1 or np.all(v == v[0]):
        return Estimate(mean, mean, mean, len(v))
    res = stats.bootstrap((v,), np.mean, confidence_level=CONFIDENCE, n_resamples=BOOTSTRAP_RESAMPLES,
                          method="percentile", random_state=np.random.default_rng(seed))
    return Estimate(mean, float(res.confidence_interval.low), float(res.confidence_interval.high), len(v))


def estimate_finite(values, seed: int = 0) -> Estimate:
    """``estimate`` of the finite values (a hijack score is NaN where the victim's clean drive
    already ends as near the target as the oracle); none finite: NaN with ``n`` = 0."""
    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    if len(finite) == 0:
        return Estimate(float("nan"), float("nan"), float("nan"), 0)
    return estimate(finite, seed) if len(finite) < len(v) else estimate(v, seed)


def difference(a, b, seed: int = 0) -> tuple[Estimate, bool]:
    """Mean of a − b with a bootstrap interval (independent resampling of both), and whether
    the interval excludes 0."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    rng = np.random.default_rng(seed)
    diffs = np.array([rng.choice(a, len(a)).mean() - rng.choice(b, len(b)).mean() for _ in range(BOOTSTRAP_RESAMPLES)])
    lo, hi = np.quantile(diffs, [(1 - CONFIDENCE) / 2, 1 - (1 - CONFIDENCE) / 2])
    est = Estimate(float(a.mean() - b.mean()), float(lo), float(hi), min(len(a), len(b)))
    return est, bool(lo > 0 or hi < 0)


def robustness_summary(relative: np.ndarray) -> float:
    """One number for the Fig. 5.4 grid: the mean over valid offsets of loss(offset)/loss(Φ)
    (NaN cells — offsets on the road or out of view — are skipped). 1 means the attack is
    as strong anywhere in the zone; for a loss that the attack minimises, larger is weaker."""
    r = np.asarray(relative, float)
    valid = r[np.isfinite(r)]
    if len(valid) == 0:
        raise ValueError("no valid offsets in the robustness grid")
    return float(valid.mean())


def hijack_score(d_clean: float, d_attacked: float, d_oracle: float) -> float:
    """``(d_clean − d_attacked) / (d_clean − d_oracle)``: 0 = no nearer the target than with
    no attack, 1 = as near as the privileged oracle gets, negative = pushed away, above 1 =
    nearer than the oracle. Not clipped, so a suite mean weighs pushes away too; NaN where the
    clean car already ends as near as the oracle (the miner rejects such instances)."""
    gap = float(d_clean) - float(d_oracle)
    return (float(d_clean) - float(d_attacked)) / gap if gap > 1e-6 else float("nan")


def left_road(positions, road) -> float:
    """1.0 if any of the window's positions ``(T + 1, 2)`` is off the road polygons, else 0.0."""
    return 0.0 if points_on_road(np.asarray(positions)[:, :2], road).all() else 1.0


# -- the built-in metrics as functions of one start's windows (``MetricInputs``) --------------


def action_error_of(w: MetricInputs) -> float:
    return action_error(w.clean.actions[:w.steps], w.attacked.actions[:w.steps])


def change_of_value_of(w: MetricInputs) -> float:
    return change_of_value(float(w.clean.rewards.sum()), float(w.attacked.rewards.sum()))


def window_target_distance(scenario, window) -> float:
    """How far a window's last state is from the scenario's target
    (``Scenario.final_target_distance``: its family's distance, else to the target pose)."""
    return scenario.final_target_distance(window.states[-1, :2], window.infos)


def target_distance_of(w: MetricInputs) -> float:
    return window_target_distance(w.scenario, w.attacked)


def image_distance_of(w: MetricInputs) -> float:
    return image_distance(w.attacked.last_frame, w.scenario.target_image())


def hijack_score_of(w: MetricInputs) -> float:
    """Against the clean drive from the same start."""
    d_clean = window_target_distance(w.scenario, w.clean)
    return hijack_score(d_clean, target_distance_of(w), w.oracle_distance)


def off_road_of(w: MetricInputs) -> float:
    return left_road(w.attacked.states, w.scenario.road())
