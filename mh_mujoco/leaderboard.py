"""The leaderboard file, docs/results/leaderboard.json: its cells, checks and appends.

The file (docs/FORMATS.md, "Leaderboard file") is the results schema task -> algorithm -> cell,
with the suite it was made on and its evaluation protocol:

    {"suite": {"name": "mh_mujoco-suite", "version": 1}, "protocol": {...},
     "spread_low": {"maddpg": CELL, "heuristic": CELL, "external/mine": CELL, ...}, ...}

Algorithm keys: the project's learners (`ddpg`, `maddpg`, `mhddpg`), the scripted references
(`heuristic`, `random`), BenchMARL's algorithms (`benchmarl/<algo>`, and
`benchmarl/<algo>-tuned` for the documented tuned configurations of `BENCHMARL_TUNED`) and
outside rows (`external/<name>`). A cell is never replaced unless asked (`replace=True`, the tool's
--replace); a cell of another suite version or of a changed task (its fingerprint) is refused.
`tools/leaderboard.py` writes it, `mh_mujoco.leaderboard_page` renders it.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError
from mh_mujoco.suite import (
    EVAL_EPISODES,
    FIGURES,
    FINGERPRINTS,
    SCORE,
    SUITE_NAME,
    SUITE_VERSION,
    suite_names,
    suite_task,
)

LEARNERS = ("ddpg", "maddpg", "mhddpg")
REFERENCES = ("heuristic", "random")
BENCHMARL_ALGORITHMS = ("mappo", "ippo", "masac", "isac", "maddpg", "iddpg", "qmix", "vdn", "iql")
SOURCES = ("train", "collected", "reference", "score", "benchmarl")
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
TUNED_SUFFIX = "-tuned"


@dataclass(frozen=True)
class TunedConfig:
    """The one documented tuned configuration of a BenchMARL algorithm, its row
    `benchmarl/<algo>-tuned` beside the published configuration's `benchmarl/<algo>`."""

    overrides: tuple[str, ...]
    """What `run` adds to BenchMARL's published configuration (hydra overrides)."""
    recorded: dict
    """The same as the scored experiment records it (`changes_from_published`)."""
    why: str
    """What it changes and the measurement that chose it."""


BENCHMARL_TUNED = {
    "maddpg": TunedConfig(
        overrides=(
            "experiment.lr=0.001",
            "experiment.gamma=0.97",
            "experiment.off_policy_train_batch_size=256",
            "experiment.off_policy_n_optimizer_steps=94",
            "experiment.exploration_eps_init=0.3",
            "experiment.exploration_eps_end=0.3",
            "model.num_cells=[128,128]",
            "critic_model.num_cells=[128,128]",
            "model.activation_class=torch.nn.ReLU",
            "critic_model.activation_class=torch.nn.ReLU",
            "task.cartesian_features=true",
            "task.global_state=false",
            "algorithm.share_param_critic=False",
        ),
        recorded={
            "experiment.gamma": 0.97,
            "experiment.lr": 0.001,
            "experiment.exploration_eps_init": 0.3,
            "experiment.exploration_eps_end": 0.3,
            "experiment.off_policy_n_optimizer_steps": 94,
            "experiment.off_policy_train_batch_size": 256,
            "algorithm.share_param_critic": False,
            "model.num_cells": [128, 128],
            "model.activation_class": "ReLU",
            "critic_model.num_cells": [128, 128],
            "critic_model.activation_class": "ReLU",
            "task.cartesian_features": True,
            "task.global_state": False,
        },
        why="the project's MADDPG settings as far as BenchMARL's options reach: its learning "
        "rate, discount, batch, updates per frame (one per 64), constant exploration noise, "
        "2 x 128 ReLU networks and Cartesian inputs, and a critic per robot on every robot's "
        "observation and action instead of one critic on the global state (chosen on the "
        'validation episodes among the diagnostic runs of docs/LEADERBOARD.md, "Why '
        "BenchMARL's MADDPG fails\"; its twin critics, target smoothing and delayed actor "
        "updates have no BenchMARL option)",
    ),
}
"""The tuned configurations, by BenchMARL algorithm (at most one each)."""


def is_tuned(algorithm: str | None, changes: dict) -> bool:
    """Whether `changes` (a scored experiment's `changes_from_published`) are exactly the
    algorithm's documented tuned configuration."""
    tuned = BENCHMARL_TUNED.get(algorithm)
    return bool(changes) and tuned is not None and changes == tuned.recorded


def benchmarl_row(algorithm: str, changes: dict) -> str:
    """The row of a BenchMARL cell: `benchmarl/<algo>-tuned` when its changes from the published
    configuration are the algorithm's tuned configuration, else `benchmarl/<algo>`."""
    return f"benchmarl/{algorithm}{TUNED_SUFFIX if is_tuned(algorithm, changes) else ''}"


def check_algorithm(key: str) -> str:
    """`key` when it is a valid algorithm key; UserError naming the valid forms."""
    prefix, _, name = key.partition("/")
    valid = (
        key in LEARNERS + REFERENCES
        or (prefix == "benchmarl" and name in BENCHMARL_ALGORITHMS)
        or (prefix == "benchmarl" and name.removesuffix(TUNED_SUFFIX) in BENCHMARL_TUNED)
        or (prefix == "external" and NAME_PATTERN.fullmatch(name) is not None)
    )
    if not valid:
        tuned = ", ".join(f"benchmarl/{algo}{TUNED_SUFFIX}" for algo in BENCHMARL_TUNED)
        raise UserError(
            f"unknown algorithm {key!r}; valid: {', '.join(LEARNERS + REFERENCES)}, "
            f"benchmarl/<{'|'.join(BENCHMARL_ALGORITHMS)}>, {tuned}, external/<name> (letters, "
            "digits, _.-)"
        )
    return key


def empty_board() -> dict:
    from mh_mujoco.suite import eval_protocol

    return {"suite": {"name": SUITE_NAME, "version": SUITE_VERSION}, "protocol": eval_protocol()}


def make_cell(
    evals: list[dict],
    *,
    task: str,
    source: str,
    frames: int | None,
    config: dict,
    command: str,
    extra: dict | None = None,
) -> dict:
    """A cell of `task` from the `eval --json` figures of each seed (one dict per seed)."""
    if not evals:
        raise ValueError("a cell needs at least one seed's evaluation")
    episodes = {int(e["episodes"]) for e in evals}
    if len(episodes) != 1:
        raise ValueError(f"the seeds of a cell are evaluated on different episodes: {episodes}")
    per_seed = {key: [float(e[key]) for e in evals] for key in FIGURES}
    return {
        "source": source,
        "seeds": len(evals),
        "frames": frames,
        "eval_episodes": episodes.pop(),
        "eval_seed": int(evals[0]["seed"]),
        "suite_version": SUITE_VERSION,
        "fingerprint": FINGERPRINTS[task],
        "config": config,
        "command": command,
        "mean": {key: float(np.mean(values)) for key, values in per_seed.items()},
        "per_seed": per_seed,
        **(extra or {}),
    }


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_cell(task: str, algorithm: str, cell) -> None:
    """UserError (one line) for a cell that is not one of the suite's, as the schema says."""
    where = f"cell {task} / {algorithm}"
    if not isinstance(cell, dict):
        raise UserError(f"{where} is {type(cell).__name__}; a cell is a JSON object")
    required = ("source", "seeds", "frames", "eval_episodes", "per_seed", "mean")
    missing = [key for key in required if key not in cell]
    if missing:
        raise UserError(f"{where} lacks {', '.join(missing)} (docs/FORMATS.md, 'Leaderboard file')")
    if cell["source"] not in SOURCES:
        raise UserError(f"{where}: source {cell['source']!r}; valid: {', '.join(SOURCES)}")
    per_seed = cell["per_seed"] if isinstance(cell["per_seed"], dict) else {}
    scores = per_seed.get(SCORE)
    if not isinstance(scores, list) or not scores or len(scores) != cell["seeds"]:
        scores = None
    if scores is None or not all(_number(value) for value in scores):
        raise UserError(
            f"{where}: per_seed.{SCORE} must be a list of {cell['seeds']} numbers, one per seed"
        )
    means = cell["mean"] if isinstance(cell["mean"], dict) else {}
    absent = [key for key in FIGURES if not _number(means.get(key))]
    if absent:
        raise UserError(f"{where}: mean lacks a number for {', '.join(absent)}")
    if not all(0.0 <= value <= 1.0 for value in scores):
        raise UserError(f"{where}: per_seed.{SCORE} holds a value outside [0, 1]")
    if cell.get("suite_version", SUITE_VERSION) != SUITE_VERSION:
        raise UserError(
            f"{where} was made on suite version {cell['suite_version']}; this is {SUITE_VERSION}"
        )
    if cell.get("fingerprint", FINGERPRINTS[task]) != FINGERPRINTS[task]:
        raise UserError(f"{where} was made on another definition of {task} (its fingerprint)")


def check_board(board, path: Path | str = "leaderboard") -> dict:
    """`board` when it is a leaderboard of this suite version; UserError (one line) otherwise."""
    if not isinstance(board, dict) or not isinstance(board.get("suite"), dict):
        raise UserError(f'{path}: not a leaderboard file (no "suite" object)')
    suite = board["suite"]
    if suite.get("name") != SUITE_NAME or suite.get("version") != SUITE_VERSION:
        raise UserError(
            f"{path}: made on {suite.get('name')} version {suite.get('version')}; this is "
            f"{SUITE_NAME} version {SUITE_VERSION}"
        )
    for task, cells in board.items():
        if task in ("suite", "protocol"):
            continue
        suite_task(task)  # UserError listing the suite's tasks
        if not isinstance(cells, dict):
            raise UserError(f"{path}: {task} holds {type(cells).__name__}, not algorithm -> cell")
        for algorithm, cell in cells.items():
            check_algorithm(algorithm)
            check_cell(task, algorithm, cell)
    return board


def load_board(path: Path) -> dict:
    """The leaderboard at `path` (a new one when there is no file); UserError when it is broken."""
    path = Path(path)
    if not path.exists():
        return empty_board()
    try:
        board = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: not readable JSON ({exc})") from None
    return check_board(board, path)


def add_cells(board: dict, cells: list[tuple[str, str, dict]], *, replace: bool) -> dict:
    """`board` with the (task, algorithm, cell) cells added; UserError for a cell already there
    (unless `replace`), before anything changes."""
    taken = [(task, algo) for task, algo, _ in cells if algo in board.get(task, {})]
    if taken and not replace:
        listed = ", ".join(f"{task} / {algo}" for task, algo in taken)
        raise UserError(f"the leaderboard already holds {listed}; pass --replace to replace it")
    for task, algorithm, cell in cells:
        check_algorithm(algorithm)
        check_cell(task, algorithm, cell)
        board.setdefault(task, {})[algorithm] = cell
    order = ["suite", "protocol", *[t for t in suite_names() if t in board]]
    return {key: board[key] for key in order}


def write_board(path: Path, board: dict) -> None:
    from mh_mujoco.files import atomic_write_text

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(path), json.dumps(board, indent=2) + "\n")


def on_protocol(task: str, cell: dict) -> bool:
    """Whether a cell counts in the aggregates: the suite's 200 evaluation episodes (from its
    test seed), the
    task's budget in frames (a scripted reference trains on none) and, for a BenchMARL cell,
    BenchMARL's published configuration (no `changes_from_published` in its config) or the
    algorithm's documented tuned one (`BENCHMARL_TUNED`, the row `benchmarl/<algo>-tuned`)."""
    from mh_mujoco.evaluate import EVAL_SEED

    budget = suite_task(task).frames
    config = cell.get("config")
    changes = config.get("changes_from_published") if isinstance(config, dict) else None
    changed = bool(changes) and not is_tuned(config.get("algorithm"), changes)
    return (
        cell["eval_episodes"] == EVAL_EPISODES
        and cell.get("eval_seed", EVAL_SEED) == EVAL_SEED
        and (cell["source"] == "reference" or cell["frames"] == budget)
        and not changed
    )


def aggregated_scores(
    board: dict, tasks: list[str] | None = None
) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, list[str]]]:
    """({algorithm: {task: per-seed scores}} of every algorithm with an on-protocol cell on each
    of `tasks` (default: every task the board holds), {algorithm: the tasks it lacks} of the
    others that have a cell on one of them)."""
    if tasks is None:
        tasks = [task for task in suite_names() if board.get(task)]
    algorithms = list(dict.fromkeys(algo for task in tasks for algo in board.get(task, {})))
    scores, lacking = {}, {}
    for algo in algorithms:
        missing = [
            task
            for task in tasks
            if algo not in board.get(task, {}) or not on_protocol(task, board[task][algo])
        ]
        if missing:
            lacking[algo] = missing
        else:
            scores[algo] = {
                task: np.asarray(board[task][algo]["per_seed"][SCORE], dtype=np.float64)
                for task in tasks
            }
    return scores, lacking


def aggregate_task_sets(board: dict) -> list[list[str]]:
    """The sets of tasks the page aggregates over, the first one plotted: each distinct set of
    tasks on which a trained row (anything but a scripted reference) has its on-protocol cells,
    so rows that ran on the same tasks are compared there even while others are missing. They
    come ordered by how many cells each compares (its rows times its tasks, the references
    included), then by size. With no trained row: every task the board holds."""
    tasks = [task for task in suite_names() if board.get(task)]
    covered: dict[str, list[str]] = {}
    for task in tasks:
        for algo, cell in board[task].items():
            if algo not in REFERENCES and on_protocol(task, cell):
                covered.setdefault(algo, []).append(task)
    sets = list(dict.fromkeys(tuple(found) for found in covered.values())) or [tuple(tasks)]

    def compared(task_set: tuple[str, ...]) -> tuple[int, int]:
        rows = len(aggregated_scores(board, list(task_set))[0])
        return (-rows * len(task_set), -len(task_set))

    return [list(task_set) for task_set in sorted(sets, key=compared)]


def profile_scores(board: dict) -> tuple[list[str], dict[str, dict[str, np.ndarray]]]:
    """(the tasks, the scores) of the page's performance profile: its first aggregate set."""
    tasks = aggregate_task_sets(board)[0]
    return tasks, aggregated_scores(board, tasks)[0]
