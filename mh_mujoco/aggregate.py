"""Aggregates across tasks with their uncertainty, by the definitions of rliable (Agarwal et al.,
"Deep RL at the edge of the statistical precipice", NeurIPS 2021; google-research/rliable).

Scores are given per task as the runs (seeds) of one algorithm: `{task: (n_task,) scores}`.
- **IQM**, the interquartile mean: the mean of the middle half of every run's score pooled over
  tasks (rliable's `aggregate_iqm`, `scipy.stats.trim_mean(scores, 0.25, axis=None)`: of n
  sorted scores, int(0.25 n) are cut from each end).
- **Mean**: the mean over tasks of each task's mean over runs (rliable's `aggregate_mean`).
- **Stratified bootstrap CI**: each replicate resamples, within every task, that task's runs
  with replacement (rliable's `StratifiedBootstrap` without task bootstrap); the interval is the
  2.5 and 97.5 percentiles of the statistic over the replicates (rliable's "percentile" method).
  rliable uses 50,000 replicates for interval estimates and 2,000 for performance profiles; so
  do these defaults. Unlike rliable's (runs x tasks) matrix, tasks may have different numbers of
  runs: each is resampled at its own size.
- **Performance profile** (rliable's score distribution): for each threshold tau, the fraction
  of all runs, pooled over tasks, whose score is above tau; its band is the same bootstrap's.
The bootstrap is seeded (`numpy.random.default_rng(seed)`, one fresh generator per call), so
the figures are the same on every run. numpy only.
"""

from __future__ import annotations

import numpy as np

INTERVAL_REPS = 50_000
PROFILE_REPS = 2_000
BOOTSTRAP_SEED = 0


def _pooled(scores: dict[str, np.ndarray]) -> np.ndarray:
    runs = [np.asarray(values, dtype=np.float64).reshape(-1) for values in scores.values()]
    if not runs or any(len(values) == 0 for values in runs):
        raise ValueError("every task needs at least one run's score")
    return np.concatenate(runs)


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray:
    """Interquartile mean along `axis`: int(0.25 n) values cut from each end of the sorted n."""
    ordered = np.sort(np.asarray(values, dtype=np.float64), axis=axis)
    n = ordered.shape[axis]
    cut = int(0.25 * n)
    return np.take(ordered, np.arange(cut, n - cut), axis=axis).mean(axis=axis)


def aggregate_iqm(scores: dict[str, np.ndarray]) -> float:
    """IQM of every run's score pooled over the tasks."""
    return float(iqm(_pooled(scores)))


def aggregate_mean(scores: dict[str, np.ndarray]) -> float:
    """Mean over tasks of each task's mean score."""
    _pooled(scores)
    return float(np.mean([np.mean(values) for values in scores.values()]))


def stratified_replicates(
    scores: dict[str, np.ndarray], reps: int, seed: int = BOOTSTRAP_SEED
) -> list[np.ndarray]:
    """Per task, (reps, n_task) resampled scores: each row draws the task's runs with
    replacement."""
    _pooled(scores)
    rng = np.random.default_rng(seed)
    replicates = []
    for values in scores.values():
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        replicates.append(values[rng.integers(0, len(values), size=(reps, len(values)))])
    return replicates


def _percentiles(statistics: np.ndarray) -> tuple[float, float]:
    low, high = np.percentile(statistics, [2.5, 97.5], axis=0)
    return float(low), float(high)


def interval_estimates(
    scores: dict[str, np.ndarray], reps: int = INTERVAL_REPS, seed: int = BOOTSTRAP_SEED
) -> dict[str, float]:
    """IQM and mean with their 95 % stratified bootstrap intervals: iqm, iqm_low, iqm_high,
    mean, mean_low, mean_high, tasks, runs."""
    replicates = stratified_replicates(scores, reps, seed)
    pooled = np.concatenate(replicates, axis=1)  # (reps, runs over every task)
    iqm_low, iqm_high = _percentiles(iqm(pooled, axis=1))
    means = np.mean([task.mean(axis=1) for task in replicates], axis=0)
    mean_low, mean_high = _percentiles(means)
    return {
        "iqm": aggregate_iqm(scores),
        "iqm_low": iqm_low,
        "iqm_high": iqm_high,
        "mean": aggregate_mean(scores),
        "mean_low": mean_low,
        "mean_high": mean_high,
        "tasks": len(scores),
        "runs": int(pooled.shape[1]),
    }


def performance_profile(
    scores: dict[str, np.ndarray],
    taus: np.ndarray,
    reps: int = PROFILE_REPS,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T,) fraction of runs with a score above each tau, and its (T,) 95 % band low, high."""
    taus = np.asarray(taus, dtype=np.float64)
    profile = (_pooled(scores)[:, None] > taus[None, :]).mean(axis=0)
    pooled = np.concatenate(stratified_replicates(scores, reps, seed), axis=1)
    fractions = (pooled[:, :, None] > taus[None, None, :]).mean(axis=1)  # (reps, T)
    low, high = np.percentile(fractions, [2.5, 97.5], axis=0)
    return profile, low, high
