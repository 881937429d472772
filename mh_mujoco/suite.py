"""The benchmark suite: the tasks a paper reports on, their budgets and the evaluation protocol.

`mh-mujoco suite [--json]` lists it; `tools/leaderboard.py` trains and scores on it and writes
docs/results/leaderboard.json, from which docs/LEADERBOARD.md is generated.

The suite (`SUITE_NAME` version `SUITE_VERSION`) is eight tasks: the paper's task in each
shipped arena (low, mid, high, warehouse) and its nearest-first variant there, where no robot is
told its goal (`spread_low_nearest`; in the arenas with obstacles `*_nearest_path`, which adds 8
rays of 1 m on the real robots and the path view of subgoals, docs/MODEL.md "Options").

**Budget.** Every task has one budget in env frames (real steps of one environment, counted
over all B parallel environments together), the same for every algorithm: 600,000 frames, i.e.
15,000 episodes of T = 40 real steps. Why that figure:
- it is the budget at which the project's named recipes (`mh-mujoco recipes`) reach the
  figures of docs/RESULTS.md's headline, so a row that beats them does so at the budget they
  were given;
- it is a tenth of the paper's 150,000 episodes and a fifth of BenchMARL's default experiment
  (3,000,000 frames): a budget that rewards sample efficiency, as MPE-style benchmarks do, and
  that one cell of the project's learners trains in 20-80 minutes on one CPU core
  (`train_wall_s_mean` of those results files), so a table of 3 seeds fits a small machine;
- one figure for every task keeps the aggregates across tasks comparable (each task's scores
  come from the same effort).
An on-policy learner given more frames is another row (name its budget), never this one.

**Protocol** (`eval_protocol()`): the deterministic policy on 200 fixed episodes, reset seeds
from 100000 on (`mh_mujoco.evaluate.EVAL_SEED`, never used for training or selection), run in
rounds of min(64, episodes) environments with round r reset by seed 100000 + r, exactly as
`mh-mujoco eval` does, so every row is scored on the same episodes. Figures: success at 0.1,
0.2 and 0.3 m (every goal with a robot centre within the radius at the last real step; 0.1 m is
the score), coverage (the share of goals covered), the median worst-goal distance (m), robot
contacts and obstacle contacts per episode.

**Versioning.** A task is fixed by its `TaskSpec`: `FINGERPRINTS` holds a hash of each task's
`TaskSpec.to_dict()`, and tests/test_suite.py holds the tasks to them. Changing a suite task,
its budget or the protocol is a new `SUITE_VERSION` (with new fingerprints); leaderboard cells
record the version and fingerprint they were made on, and the leaderboard refuses to mix them.

Importing this module imports neither torch nor mujoco.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass

from mh_mujoco.errors import UserError

SUITE_NAME = "mh_mujoco-suite"
SUITE_VERSION = 1
EVAL_EPISODES = 200
"""Evaluation episodes per cell."""
EVAL_ROUND = 64
"""Environments per evaluation round (`mh-mujoco eval` runs min(64, episodes))."""
SCORE = "success_rate_at_0.1m"
"""The figure a cell is ranked by (and the aggregates are taken over)."""
FIGURES = (
    "success_rate_at_0.1m",
    "success_rate_at_0.2m",
    "success_rate_at_0.3m",
    "coverage",
    "worst_goal_distance_median_m",
    "collisions_mean",
    "obstacle_hits_mean",
)
"""The `eval --json` figures a leaderboard cell keeps per seed."""
FRAMES = 600_000
"""The budget of every suite task in env frames (15,000 episodes of 40 real steps)."""


@dataclass(frozen=True, kw_only=True)
class SuiteTask:
    """One task of the suite."""

    task: str
    """Task name in tasks/."""
    arena: str
    """The arena it plays in."""
    kind: str
    """"paper" (the paper's task) or "nearest" (goals nearest-first, no assignment given)."""
    frames: int = FRAMES
    """Training budget in env frames, the same for every algorithm."""

    def spec(self):
        """The task's TaskSpec (loads tasks/)."""
        from mh_mujoco.task import load_task

        return load_task(self.task)

    def episodes(self) -> int:
        """The budget as `train --episodes` (frames / the task's T real steps)."""
        steps = self.spec().episode_steps
        if self.frames % steps:
            raise ValueError(f"{self.task}: {self.frames} frames is no whole number of episodes")
        return self.frames // steps


SUITE: tuple[SuiteTask, ...] = (
    SuiteTask(task="spread_low", arena="low", kind="paper"),
    SuiteTask(task="spread_mid", arena="mid", kind="paper"),
    SuiteTask(task="spread_high", arena="high", kind="paper"),
    SuiteTask(task="warehouse", arena="warehouse", kind="paper"),
    SuiteTask(task="spread_low_nearest", arena="low", kind="nearest"),
    SuiteTask(task="spread_mid_nearest_path", arena="mid", kind="nearest"),
    SuiteTask(task="spread_high_nearest_path", arena="high", kind="nearest"),
    SuiteTask(task="warehouse_nearest_path", arena="warehouse", kind="nearest"),
)
"""The suite's tasks, paper tasks first."""

FINGERPRINTS = {
    "spread_low": "c4da43c5fdc9",
    "spread_mid": "bec27dbf7873",
    "spread_high": "02bbb813f81a",
    "warehouse": "b79f8b86e31d",
    "spread_low_nearest": "ef37f3ba686c",
    "spread_mid_nearest_path": "334cbeaa1b50",
    "spread_high_nearest_path": "2443f61995f2",
    "warehouse_nearest_path": "8227cb374003",
}
"""`task_fingerprint` of each suite task at SUITE_VERSION (tests/test_suite.py checks them)."""


LATER_FIELDS = ("heading_view", "arena_curriculum_rounds")
"""TaskSpec fields added after SUITE_VERSION 1 whose default keeps the model: a fingerprint
leaves each out while it is at its default, so that adding one changes no suite task."""


def task_fingerprint(spec) -> str:
    """The first 12 hex digits of the SHA-256 of a TaskSpec's `to_dict()` as sorted JSON
    (without the `LATER_FIELDS` at their defaults)."""
    data = spec.to_dict()
    defaults = {f.name: f.default for f in dataclasses.fields(spec)}
    for name in LATER_FIELDS:
        if data.get(name) == defaults[name]:
            del data[name]
    text = json.dumps(data, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def suite_names() -> list[str]:
    return [entry.task for entry in SUITE]


def suite_task(name: str) -> SuiteTask:
    """The suite's entry of task `name`; UserError listing the suite's tasks."""
    for entry in SUITE:
        if entry.task == name:
            return entry
    raise UserError(f"{name!r} is not a suite task; the suite's tasks: {', '.join(suite_names())}")


def eval_protocol() -> dict:
    """The evaluation protocol as data: episodes, seed, round size, radii, figures, score."""
    from mh_mujoco.evaluate import EVAL_SEED, REPORT_RADII

    return {
        "episodes": EVAL_EPISODES,
        "seed": EVAL_SEED,
        "round_envs": EVAL_ROUND,
        "success_radii_m": list(REPORT_RADII),
        "figures": list(FIGURES),
        "score": SCORE,
    }


def suite_listing() -> dict:
    """The suite as `mh-mujoco suite --json` prints it (loads the tasks, not mujoco)."""
    rows = []
    for entry in SUITE:
        spec = entry.spec()
        rows.append(
            {
                "task": entry.task,
                "arena": entry.arena,
                "kind": entry.kind,
                "frames": entry.frames,
                "episodes": entry.episodes(),
                "episode_steps": spec.episode_steps,
                "num_robots": spec.num_robots,
                "num_goals": spec.num_goals,
                "fingerprint": task_fingerprint(spec),
            }
        )
    return {"suite": SUITE_NAME, "version": SUITE_VERSION, "tasks": rows}
