"""Evaluation during training (`train --eval-every EPISODES`): the run dir's `evals.csv`.

After the round that reaches or crosses each multiple of `eval_every` episodes, the trainer runs
the current greedy policy (`learn.policy.GreedyPolicy`: what `mh-mujoco eval RUN_DIR` runs) for
`eval_episodes` episodes on the fixed validation episodes (`mh_mujoco.evaluate.VALIDATION_SEED`
on, in rounds of B = min(64, eval_episodes): the figures `mh-mujoco eval RUN_DIR --seed 50000
--episodes N` gives on a checkpoint of that episode). The validation env is its own instance:
the training env, learner and random streams are untouched, so a run trains bit-identically with
or without evaluations. One `evals.csv` row per evaluation: the training episode, env steps and
training wall seconds (`wall_s`, which excludes evaluations) it was made at, the seconds the
evaluation took (`eval_wall_s`) and `mh_mujoco.evaluate.summarise`'s figures.

`time_to_success` reads the episodes and training seconds at which a run first reached 50 %,
80 % and 90 % evaluated success, for results files (`learn.sweep`).
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

from mh_mujoco.env import HierarchyEnv
from mh_mujoco.errors import UserError
from mh_mujoco.evaluate import (
    REPORT_RADII,
    VALIDATION_SEED,
    run_episodes,
    summarise,
    validation_seeds,
)

EVALS_FILE = "evals.csv"
DEFAULT_EVAL_EPISODES = 64
"""Validation episodes per evaluation without --eval-episodes: one round of 64 envs."""
SUMMARY_COLUMNS = (
    "success_rate",
    "coverage",
    "return_mean",
    "return_std",
    "collisions_mean",
    "obstacle_hits_mean",
    "worst_goal_distance_median_m",
    *(f"success_rate_at_{radius:.1f}m" for radius in REPORT_RADII),
)
"""`summarise`'s figures but `episodes` (the run's config.json holds eval_episodes)."""
EVAL_COLUMNS = ("episode", "env_steps", "wall_s", "eval_wall_s", *SUMMARY_COLUMNS)
SUCCESS_THRESHOLDS = (0.5, 0.8, 0.9)
"""The evaluated success rates whose first reaching `time_to_success` reports."""


def eval_num_envs(episodes: int) -> int:
    """B of the validation env: min(64, episodes), as `mh-mujoco eval` uses."""
    return min(64, episodes)


def check_eval_options(eval_every, eval_episodes, doing: str = "") -> None:
    """UserError (prefixed by `doing`) when eval_every or eval_episodes is neither None nor a
    positive integer, or the validation episodes would reach the test seeds."""
    for flag, value in (("--eval-every", eval_every), ("--eval-episodes", eval_episodes)):
        if value is not None and not (
            isinstance(value, int) and not isinstance(value, bool) and value >= 1
        ):
            raise UserError(f"{doing}{flag} must be a positive integer, got {value!r}")
    if eval_episodes is not None:
        try:
            validation_seeds(eval_episodes, eval_num_envs(eval_episodes))
        except ValueError as exc:
            raise UserError(f"{doing}--eval-episodes {eval_episodes}: {exc}") from None


class Validation:
    """The evaluations of one training run: their schedule and the validation env.

    Args:
        task: the run's TaskSpec (flat for DDPG and MADDPG: the env the learner acts in).
        flat: build the one-level env (`make_env(flat=True)`).
        every: evaluate after the round that reaches or crosses each multiple of this.
        episodes: validation episodes per evaluation.
        nthread: threads of MuJoCo's batch (0: one per CPU); the figures do not depend on it.
    """

    def __init__(self, task, *, flat: bool, every: int, episodes: int, nthread: int = 0) -> None:
        self.task, self.flat, self.nthread = task, flat, nthread
        self.every, self.episodes = every, episodes
        self.seeds = validation_seeds(episodes, eval_num_envs(episodes))
        assert self.seeds.start == VALIDATION_SEED
        self.env: HierarchyEnv | None = None
        self.next_due = every

    def start(self, episodes: int) -> None:
        """Set the schedule of a run that has recorded `episodes` (0, or a resume's)."""
        self.next_due = (episodes // self.every + 1) * self.every

    def due(self, episodes: int) -> bool:
        """Whether a round that brought the run to `episodes` ends with an evaluation."""
        return episodes >= self.next_due

    def evaluate(self, learner, *, episode: int, env_steps: int, wall_s: float) -> dict:
        """Run the validation episodes with `learner`'s greedy policy; advance the schedule past
        `episode`; returns the evals.csv row as a dict of EVAL_COLUMNS."""
        import mh_mujoco
        from mh_mujoco.learn.policy import GreedyPolicy

        started = time.perf_counter()
        if self.env is None:  # built at the first evaluation; never the training env
            self.env = mh_mujoco.make_env(
                self.task,
                num_envs=eval_num_envs(self.episodes),
                seed=VALIDATION_SEED,
                flat=self.flat,
                nthread=self.nthread,
            )
        results = run_episodes(self.env, GreedyPolicy(learner), self.episodes, self.seeds.start)
        summary = summarise(results)
        self.start(episode)
        return {
            "episode": episode,
            "env_steps": env_steps,
            "wall_s": wall_s,
            "eval_wall_s": time.perf_counter() - started,
            **{key: summary[key] for key in SUMMARY_COLUMNS},
        }


def eval_line(row: dict) -> str:
    """One evals.csv line (with its newline) of a row of EVAL_COLUMNS."""
    cells = [str(int(row["episode"])), str(int(row["env_steps"]))]
    cells += [f"{float(row['wall_s']):.3f}", f"{float(row['eval_wall_s']):.3f}"]
    cells += [f"{float(row[key]):.6g}" for key in SUMMARY_COLUMNS]
    return ",".join(cells) + "\n"


def _parse(row: list[str]) -> dict | None:
    """A well-formed evals.csv row as a dict of floats (episode and env_steps ints), else None."""
    if len(row) != len(EVAL_COLUMNS) or not row[0].isdigit() or not row[1].isdigit():
        return None
    try:
        values = [float(cell) for cell in row[2:]]
    except ValueError:
        return None
    if not all(math.isfinite(v) for v in values):
        return None
    return {"episode": int(row[0]), "env_steps": int(row[1])} | dict(
        zip(EVAL_COLUMNS[2:], values, strict=True)
    )


def _rows(path: Path) -> list[tuple[list[str], dict]]:
    try:
        with path.open(newline="") as handle:
            body = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UserError(f"{path} is unreadable ({exc})") from exc
    if body and tuple(body[0]) != EVAL_COLUMNS:
        raise UserError(f"{path} is not an evals.csv (its header is not {','.join(EVAL_COLUMNS)})")
    parsed = [(row, _parse(row)) for row in body[1:]]
    return [(row, value) for row, value in parsed if value is not None]


def checked_evals(path: Path, episodes: int) -> str:
    """The text of `path` cut to its header and its evaluations made at or before `episodes`
    (a resume's checkpoint): rows past it, written after the checkpoint by a run that was killed,
    and a torn last line are dropped; each episode's evaluation is kept once, in order. An absent
    file gives the header alone. UserError when the file is unreadable or not an evals.csv."""
    kept: dict[int, list[str]] = {}
    if path.is_file():
        for row, value in _rows(path):
            if value["episode"] <= episodes:
                kept.setdefault(value["episode"], row)
    lines = [",".join(EVAL_COLUMNS)] + [",".join(kept[e]) for e in sorted(kept)]
    return "\n".join(lines) + "\n"


def read_evals(run_dir: Path) -> list[dict]:
    """A run dir's evaluations in episode order (empty when it has no evals.csv); each a dict of
    EVAL_COLUMNS. UserError when the file is unreadable or not an evals.csv."""
    path = Path(run_dir) / EVALS_FILE
    if not path.is_file():
        return []
    rows = {value["episode"]: value for _, value in reversed(_rows(path))}  # the first kept
    return [rows[e] for e in sorted(rows)]


def time_to_success(
    evals: list[dict], thresholds: tuple[float, ...] = SUCCESS_THRESHOLDS
) -> dict[str, int | float | None]:
    """When a run first reached each evaluated success rate.

    Args:
        evals: a run's evaluations (`read_evals`), in any order.
        thresholds: success rates in [0, 1].

    Returns:
        For each threshold t (as a percentage p): `episodes_to_success_{p}` (the training episode
        of the first evaluation with success_rate >= t) and `wall_s_to_success_{p}` (its
        training wall seconds, evaluations excluded); None for both when no evaluation reached t.
    """
    ordered = sorted(evals, key=lambda row: row["episode"])
    result: dict[str, int | float | None] = {}
    for threshold in thresholds:
        percent = f"{100 * threshold:g}"
        first = next((row for row in ordered if row["success_rate"] >= threshold), None)
        result[f"episodes_to_success_{percent}"] = None if first is None else int(first["episode"])
        result[f"wall_s_to_success_{percent}"] = None if first is None else float(first["wall_s"])
    return result


def run_time_to_success(run_dir: Path) -> dict[str, int | float | None] | None:
    """`time_to_success` of a run dir's evals.csv; None when the run has no evaluations."""
    evals = read_evals(run_dir)
    return time_to_success(evals) if evals else None
