"""Learning curves of run dirs: return, coverage and success against episodes, one line per algorithm.

Runs are grouped by (task, algorithm) from their `config.json`; each group's line is the mean
over its seeds of the smoothed per-episode curve, with a min-max band over seeds. Curves are
smoothed by a moving average over about 2% of the episodes (at least 1). Seeds of one group are
cut to the shortest run. These curves are the exploring (training) policy's. Where a group's runs
have evaluations during training (`train --eval-every`, `learn.evals`), each panel also shows the
greedy policy's evaluated figure on the validation episodes (dashed, with markers; the mean over
the seeds at the evaluations they all made). matplotlib's Agg backend: no display needed.
"""

from __future__ import annotations

import csv
import json
import os
from collections import defaultdict
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError
from mh_mujoco.learn.evals import read_evals

SMOOTH_FRACTION = 0.02
PANELS = (("return", "return_mean"), ("coverage", "coverage"), ("success", "success_rate"))
"""Each panel's metrics.csv column (exploring) and evals.csv column (evaluated)."""
EXPLORING_LABEL = "exploring"
EVALUATED_LABEL = "evaluated (validation seeds)"


def _read_evals(run_dir: Path) -> dict[int, dict]:
    try:
        return {int(row["episode"]): row for row in read_evals(run_dir)}
    except UserError as exc:
        raise UserError(f"{run_dir} has an unreadable evals.csv ({exc})") from None


def _evaluated(evals: list[dict[int, dict]], key: str) -> tuple[np.ndarray, np.ndarray]:
    """The episodes every run of a group evaluated at and the mean of `key` over the runs."""
    common = sorted(set.intersection(*(set(e) for e in evals))) if all(evals) else []
    values = [np.mean([e[episode][key] for e in evals]) for episode in common]
    return np.array(common, dtype=float), np.array(values, dtype=float)


def _read_run(run_dir: Path) -> tuple[str, str, dict[str, np.ndarray]]:
    config_path, metrics_path = run_dir / "config.json", run_dir / "metrics.csv"
    if not config_path.is_file() or not metrics_path.is_file():
        raise UserError(f"{run_dir} is not a run dir (needs config.json and metrics.csv)")
    try:
        config = json.loads(config_path.read_text())
        task, algo = config["task"]["name"], config["algo"]
        with metrics_path.open(newline="") as handle:
            rows = [r for r in csv.DictReader(handle) if r.get("wall_s")]
        curves = {
            key: np.array([float(r[key]) for r in rows])
            for key in ("episode", "return", "coverage", "success")
        }
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{run_dir} has an unreadable config.json or metrics.csv ({exc})") from exc
    if len(rows) == 0:
        raise UserError(f"{run_dir}/metrics.csv has no finished episode yet")
    return task, algo, curves


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (the first points average what is there)."""
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    index = np.arange(1, len(values) + 1)
    start = np.maximum(index - window, 0)
    return (cumulative[index] - cumulative[start]) / (index - start)


def learning_figure(run_dirs: list[Path]):
    """The learning-curve figure of `run_dirs` (a matplotlib Figure of three panels: return,
    coverage, success). Each group's exploring line is labelled "<algo> (<task>, n seeds)", with
    ", exploring" added where the group has evaluations, whose line is labelled "<algo>
    (<task>) evaluated (validation seeds)"."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not run_dirs:
        raise UserError("give at least one run dir to plot")
    groups: dict[tuple[str, str], list[tuple[dict[str, np.ndarray], dict[int, dict]]]]
    groups = defaultdict(list)
    for run_dir in run_dirs:
        task, algo, curves = _read_run(Path(run_dir))
        groups[(task, algo)].append((curves, _read_evals(Path(run_dir))))
    figure, axes = plt.subplots(1, 3, figsize=(15, 4), constrained_layout=True)
    evaluated_any = False
    for (task, algo), group in sorted(groups.items()):
        runs, evals = [curves for curves, _ in group], [e for _, e in group]
        length = min(len(r["episode"]) for r in runs)
        window = max(1, int(round(SMOOTH_FRACTION * length)))
        episodes = runs[0]["episode"][:length]
        label = f"{algo} ({task}, {len(runs)} seed{'s' if len(runs) > 1 else ''})"
        for axis, (key, eval_key) in zip(axes, PANELS, strict=True):
            stacked = np.stack([smooth(r[key][:length], window) for r in runs])
            eval_episodes, eval_values = _evaluated(evals, eval_key)
            exploring = f"{label}, {EXPLORING_LABEL}" if len(eval_episodes) else label
            (line,) = axis.plot(episodes, stacked.mean(axis=0), label=exploring)
            if len(eval_episodes):
                evaluated_any = True
                axis.plot(
                    eval_episodes,
                    eval_values,
                    linestyle="--",
                    marker="o",
                    markersize=3,
                    color=line.get_color(),
                    label=f"{algo} ({task}) {EVALUATED_LABEL}",
                )
            if len(runs) > 1:
                axis.fill_between(
                    episodes,
                    stacked.min(axis=0),
                    stacked.max(axis=0),
                    color=line.get_color(),
                    alpha=0.2,
                )
    titles = ("episode return", "coverage", "success rate")
    for axis, title in zip(axes, titles, strict=True):
        axis.set_xlabel("episode")
        axis.set_title(f"{title} (smoothed, min-max over seeds)")
        axis.grid(alpha=0.3)
    for axis in axes[1:]:
        axis.set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8)
    if evaluated_any:
        axes[2].set_title("success rate (smoothed, min-max; evaluated: mean)")
        axes[2].legend(fontsize=8)
    return figure


def plot_runs(run_dirs: list[Path], out_png: Path) -> Path:
    """Write learning curves of `run_dirs` to `out_png` (`learning_figure`); returns it.

    Args:
        run_dirs: run dirs (any tasks, algorithms, seeds).
        out_png: the figure to write (atomically).
    """
    import matplotlib.pyplot as plt

    figure = learning_figure(run_dirs)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_png.with_name(f".{out_png.name}.tmp{os.getpid()}.png")
    try:
        figure.savefig(tmp, dpi=120)
        os.replace(tmp, out_png)
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(figure)
    return out_png
