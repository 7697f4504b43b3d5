"""Statistics over a suite's instances: a hierarchical bootstrap, and paired comparisons.

A suite entry holds, for every instance i, a value per (fit f, evaluation start s): an
``F × S`` matrix. The point estimate is the mean over instances of each instance's mean.
Its interval resamples what varies, level by level: instances with replacement (the
suite is a sample of the driving situations), then, within each drawn instance, its fits
and its starts with replacement; the statistic of each resample gives the bootstrap
distribution, and the interval is its 2.5th and 97.5th percentiles (``B`` = 2000 resamples,
seeded: the same values give the same interval). The **hijack rate** is the share of
instances whose mean hijack score is at least 0.5, bootstrapped the same way.

``paired_difference(a, b)`` compares two entries on the same suite: each resample draws the
same instances for both (their difference per instance is what is compared), fits and
starts independently per entry. See ``docs/results.md`` for how the leaderboard uses them.
"""

from __future__ import annotations

import warnings

import numpy as np

from roadside.bench.metrics import Estimate

B = 2000
RATE_THRESHOLD = 0.5


def nanmean(arr, axis=None) -> np.ndarray:
    """``np.nanmean``, NaN where every value is NaN, without numpy's warning: a metric that is
    undefined on a resample (a time to success where nothing succeeded) is NaN by design."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(arr, axis=axis)


def _interval(dist: np.ndarray) -> tuple[float, float]:
    """The 95 % percentile interval of a bootstrap distribution; NaN where it is all NaN."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanpercentile(dist, [2.5, 97.5])
    return float(low), float(high)


def _stack(values) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.ndim != 3 or 0 in arr.shape:
        raise ValueError(f"suite values must be (instances, fits, starts) with none empty; got shape {arr.shape}")
    return arr


def _resampled_instance_means(arr: np.ndarray, picks: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(B, n) means of the picked instances, each with its fits and starts resampled."""
    b, n = picks.shape
    _, f, s = arr.shape
    fits = rng.integers(0, f, size=(b, n, f))
    starts = rng.integers(0, s, size=(b, n, s))
    drawn = arr[picks[:, :, None, None], fits[:, :, :, None], starts[:, :, None, :]]  # (B, n, F, S)
    return nanmean(drawn, axis=(2, 3))


def _statistic(instance_means: np.ndarray, statistic: str) -> np.ndarray:
    if statistic == "mean":
        return nanmean(instance_means, axis=-1)
    if statistic == "rate":
        return (instance_means >= RATE_THRESHOLD).mean(axis=-1)
    raise ValueError(f"statistic {statistic!r} is not accepted; accepted: 'mean', 'rate'")


def hierarchical_bootstrap(values, statistic: str = "mean", resamples: int = B, seed: int = 0) -> Estimate:
    """The suite ``statistic`` of ``values`` ``(instances, fits, starts)`` with its interval."""
    arr = _stack(values)
    rng = np.random.default_rng(seed)
    point = float(_statistic(nanmean(arr, axis=(1, 2)), statistic))
    picks = rng.integers(0, arr.shape[0], size=(resamples, arr.shape[0]))
    dist = _statistic(_resampled_instance_means(arr, picks, rng), statistic)
    return Estimate(point, *_interval(dist), int(arr.shape[0]))


def paired_difference(a, b, statistic: str = "mean", resamples: int = B, seed: int = 0) -> Estimate:
    """``statistic(a) − statistic(b)`` on the same instances, paired by instance."""
    xa, xb = _stack(a), _stack(b)
    if xa.shape[0] != xb.shape[0]:
        raise ValueError(f"paired comparison needs the same instances; got {xa.shape[0]} and {xb.shape[0]}")
    rng = np.random.default_rng(seed)
    point = float(_statistic(nanmean(xa, axis=(1, 2)), statistic) - _statistic(nanmean(xb, axis=(1, 2)), statistic))
    picks = rng.integers(0, xa.shape[0], size=(resamples, xa.shape[0]))
    dist = (_statistic(_resampled_instance_means(xa, picks, rng), statistic)
            - _statistic(_resampled_instance_means(xb, picks, rng), statistic))
    return Estimate(point, *_interval(dist), int(xa.shape[0]))


def instance_values(entry: dict, metric: str) -> np.ndarray:
    """``(instances, fits, starts)`` of one metric of a suite entry, instances in name order."""
    fits, starts = len(entry["fit_seeds"]), len(entry["eval_seeds"])
    rows = []
    for name in sorted(entry["scenarios"]):
        per_seed = entry["scenarios"][name]["per_seed"]
        if metric not in per_seed:
            raise ValueError(f"entry {entry.get('id')!r}: instance {name!r} has no {metric!r}")
        rows.append(np.asarray(per_seed[metric], dtype=np.float64).reshape(fits, starts))
    return np.stack(rows)
