"""Training runs: the run dir contract of docs/FORMATS.md (evaluation: `commands.evaluate`).

A run dir holds `config.json` (resolved task, algorithm, profile, seed, versions), `metrics.csv`
(one row per finished episode), `commands.jsonl` (one line per start or resume:
`record_command`), `checkpoints/ckpt_<episodes>.pt` (written atomically: tmp file, fsync,
os.replace; only tensors and primitive containers, loaded with `weights_only=True`),
TensorBoard events when `tensorboard` is importable, `evals.csv` with `--eval-every` (one row per
evaluation during training on the validation episodes: `learn.evals`), and `eval.json` after
`commands.evaluate`.

Episodes run in rounds of B synchronous envs. Every algorithm gets the same real-step budget per
episode, T = prod(H_k) (DDPG and MADDPG run the flat task, T real steps against the goals).
With `--episodes` not a multiple of B the last round's surplus episodes are played (and learned
from) but not yet recorded: the checkpoint keeps their metrics rows (`pending_metrics`), and a
resume records them first, so that resuming to any total is bit-identical to training straight
through (a checkpoint from before that record, inside a round, is refused for --resume).

Surviving a kill (SIGKILL included): metrics rows are appended one write() per round and
fsynced before each checkpoint; `--resume` loads the newest checkpoint, keeps exactly the rows
of its episodes (dropping later rows and a torn last line), deletes temp files a killed writer
left, and replays the lost rounds, so at most one checkpoint interval (`checkpoint_every`
episodes or `checkpoint_seconds`) is lost. evals.csv is kept the same way: its rows are fsynced
before each checkpoint and a resume keeps the evaluations made at or before the checkpoint's
episodes, then continues the schedule. Every check (config, checkpoint, metrics) runs before
anything in the run dir changes. A trainer holds an flock on the run dir for its lifetime, so a
second trainer on the same dir is refused; the kernel releases it when the process dies.

`train --seeds S1,S2,...` (`TrainConfig.seeds`, `train_seeds`) trains S such run dirs in one
process with one seed-stacked learner (`run.SeedRuns`): every seed's dir is checked and locked
before any is written, each gets its own files as above, and a resume continues all of them
from the newest checkpoint they share.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import platform
import shlex
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from mh_mujoco.errors import UserError
from mh_mujoco.learn.evals import (
    DEFAULT_EVAL_EPISODES,
    EVAL_COLUMNS,
    EVALS_FILE,
    Validation,
    check_eval_options,
    checked_evals,
    eval_line,
)
from mh_mujoco.learn.maddpg import PROFILES, Profile
from mh_mujoco.learn.mhddpg import (
    ALGORITHMS,
)
from mh_mujoco.learn.overrides import apply_overrides, with_flag_changes
from mh_mujoco.learn.run import Run, SeedRuns
from mh_mujoco.learn.run_checks import (
    StoredRun,
    check_run_options,
    exclusive,
    prepare_run_dir,
)
from mh_mujoco.learn.rundir import (
    atomic_write_text,
    checked_metrics,
    latest_checkpoint,
    load_checkpoint,
    save_checkpoint,
    stray_temp_files,
)
from mh_mujoco.task import TaskSpec, load_task

METRIC_COLUMNS = (
    "episode",
    "env_steps",
    "return",
    "success",
    "coverage",
    "collisions",
    "obstacle_hits",
    "wall_s",
)
COMMANDS_FILE = "commands.jsonl"
"""One JSON line per start or resume of a run (`record_command`)."""
STAT_KEYS = ("return", "success", "coverage", "collisions", "obstacle_hits")


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """One training run; the CLI flags map onto these fields."""

    task: str | Path | TaskSpec
    """Task name in tasks/, a task file, or a TaskSpec."""
    algo: str
    """One of ALGORITHMS."""
    episodes: int = 1000
    """The run's total of recorded episodes (with resume: train up to this total)."""
    seed: int = 0
    """Seeds weights, noise, minibatches and the episodes' spawns and goals."""
    seeds: tuple[int, ...] = ()
    """`--seeds 0,1,2`: S runs, one per seed (`seed` unused), trained in one process with one
    seed-stacked learner (`learn.seeds`): run dirs `out/s<seed>` (without `out`, each seed's
    lone default). Each run dir is its lone run's (same files, its checkpoints a lone run's),
    and its training equals its lone run's up to float rounding; its wall_s is the batched
    process's."""
    num_envs: int | None = None
    """B, parallel envs (None: min(64, episodes); on resume: the run's own)."""
    out: Path | None = None
    """Run dir (None: runs/<task>_<algo>_s<seed>)."""
    resume: bool = False
    """Continue the run in `out` from its latest checkpoint."""
    profile: str = "paper"
    """Hyper-parameter profile: a key of PROFILES."""
    update_every: int | None = None
    """Override the profile's transitions per update round."""
    learning_starts: int | None = None
    """Override the profile's buffer rows before updates start."""
    buffer_capacity: int | None = None
    """Override the profile's replay rows per level."""
    batch_size: int | None = None
    """Override the profile's minibatch rows."""
    overrides: dict = field(default_factory=dict)
    """`--set FIELD=VALUE`: Profile fields by name, the task's RewardSpec fields as
    `reward.NAME` and its plain TaskSpec fields as `task.NAME` (`learn.overrides`), applied
    after the fields above; kept in config.json."""
    recipe: dict | None = None
    """`train --recipe NAME`: the recipe's fields and, under "changes", what this run changed
    of its budget (`learn.recipes`); config.json keeps its name as "recipe" and this dict as
    "recipe_resolved"."""
    checkpoint_every: int = 10_000
    """Checkpoint after the round that crosses each multiple of this many episodes (and at the end)."""
    eval_every: int | None = None
    """Evaluate the greedy policy on the validation episodes after the round that reaches or
    crosses each multiple of this many episodes, into evals.csv (`learn.evals`); None: never
    (on resume: the run's own, which a different value may not change)."""
    eval_episodes: int | None = None
    """Validation episodes per evaluation (None: 64; on resume: the run's own)."""
    checkpoint_seconds: float = 300.0
    """Also checkpoint when this much wall time has passed since the last one. A checkpoint
    holds the replay buffers (up to ~0.4 GB per full level-0 buffer of 3 robots)."""
    progress: bool = True
    """Show a tqdm bar on stderr."""
    learner_threads: int = 2
    """2: MH-DDPG's upper levels run their update rounds on a helper thread while this thread
    plays and learns the levels below (`mhddpg.run_episode`); 1: this thread alone. The trained
    result is the same; 2 is faster when a second core is free (docs/BENCHMARKS.md, "Training
    throughput"). DDPG and MADDPG (one level) run on this thread either way."""
    physics_threads: int = 0
    """Threads of MuJoCo's batch stepping the B envs (0: one per CPU). Results do not depend
    on it (each env is stepped on one thread); a sweep running several cells on one node
    caps it (`tools/reproduce.py --cpus-per-cell`)."""
    command: tuple[str, ...] = ()
    """The command line that started this training (`mh-mujoco train ...`; empty for a library
    call): appended, with the episodes it starts from, to the run dir's `commands.jsonl`."""
    num_threads: int = 1
    """torch.set_num_threads. 1: the minibatches are small, and OpenMP threads spinning
    against MuJoCo's batch threads on a 2-core machine made MH-DDPG training 17-31x slower
    with 2 threads, measured under load (`python tools/experiments/bench_torch_threads.py`;
    docs/BENCHMARKS.md)."""


def _validate(config: TrainConfig) -> None:
    if config.algo not in ALGORITHMS:
        raise UserError(f"unknown algorithm {config.algo!r}; valid: {', '.join(ALGORITHMS)}")
    if config.profile not in PROFILES:
        raise UserError(f"unknown profile {config.profile!r}; valid: {', '.join(PROFILES)}")
    if not (isinstance(config.episodes, int) and config.episodes >= 1):
        raise UserError(f"--episodes must be a positive integer, got {config.episodes!r}")
    if not (isinstance(config.seed, int) and config.seed >= 0):
        raise UserError(f"--seed must be a non-negative integer, got {config.seed!r}")
    if config.seeds:
        if not all(isinstance(s, int) and s >= 0 for s in config.seeds):
            raise UserError(f"--seeds must be non-negative integers, got {list(config.seeds)!r}")
        if len(set(config.seeds)) != len(config.seeds):
            raise UserError(f"--seeds must be different seeds, got {list(config.seeds)!r}")
    if config.num_envs is not None and not (
        isinstance(config.num_envs, int) and config.num_envs >= 1
    ):
        raise UserError(f"--num-envs must be a positive integer, got {config.num_envs!r}")
    for name in ("update_every", "learning_starts", "buffer_capacity", "batch_size"):
        value = getattr(config, name)
        if value is not None and not (isinstance(value, int) and value >= 1):
            raise UserError(f"--{name.replace('_', '-')} must be a positive integer, got {value!r}")
    if not (isinstance(config.checkpoint_every, int) and config.checkpoint_every >= 1):
        raise UserError(
            f"--checkpoint-every must be a positive integer, got {config.checkpoint_every!r}"
        )
    if not (isinstance(config.physics_threads, int) and config.physics_threads >= 0):
        raise UserError(
            f"--threads must be an integer >= 0 (0: one per CPU), got {config.physics_threads!r}"
        )
    if config.learner_threads not in (1, 2):
        raise UserError(f"learner_threads must be 1 or 2, got {config.learner_threads!r}")
    check_eval_options(config.eval_every, config.eval_episodes)
    if config.eval_episodes is not None and config.eval_every is None and not config.resume:
        raise UserError("--eval-episodes needs --eval-every EPISODES (how often to evaluate)")
    if not config.checkpoint_seconds > 0:
        raise UserError(f"checkpoint_seconds must be > 0, got {config.checkpoint_seconds!r}")


def resolve_profile(config: TrainConfig, task: TaskSpec) -> tuple[Profile, TaskSpec]:
    """The profile and task with the config's overrides applied (UserError when one does
    not fit)."""
    changes = with_flag_changes(config, config.overrides)
    profile, task = apply_overrides(PROFILES[config.profile], task, changes)
    check_run_options(profile, task, config.algo)
    return profile, task


def _versions() -> dict[str, str]:
    import mujoco

    import mh_mujoco

    return {
        "mh_mujoco": mh_mujoco.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "python": platform.python_version(),
    }


def train(config: TrainConfig) -> Path | list[Path]:
    """Train (or resume) a run; returns its run dir (with `seeds`: the list of the seeds' run
    dirs). Raises UserError for a user's mistake."""
    _validate(config)
    task = load_task(config.task)
    resolve_profile(config, task)  # a bad --set is refused before the run dir is touched
    if config.seeds:
        return train_seeds(config, task)
    run_dir, stored = prepare_run_dir(config, task)
    created = stored is None and not run_dir.exists()
    if stored is None:  # nothing in it yet (checked); the lock needs the directory
        run_dir.mkdir(parents=True, exist_ok=True)
    try:
        with exclusive(run_dir):
            if stored is None and (run_dir / "config.json").exists():
                raise UserError(f"run dir {run_dir} was started meanwhile by another process")
            return _train_locked(config, task, run_dir, stored)
    except BaseException:
        if created:  # a refusal before anything was written leaves no empty run dir behind
            with contextlib.suppress(OSError):
                run_dir.rmdir()
        raise


def _train_locked(
    config: TrainConfig, task: TaskSpec, run_dir: Path, stored: StoredRun | None
) -> Path:
    opened = _open_run(config, task, run_dir, stored)
    try:
        _train_loop([opened], config)
    finally:
        opened.run.learner.close()
    return run_dir


@dataclass
class _OpenRun:
    """A run ready to train: its live state and its run dir's files."""

    run: Run
    config: TrainConfig
    run_dir: Path
    validation: Validation | None


def _open_run(
    config: TrainConfig,
    task: TaskSpec,
    run_dir: Path,
    stored: StoredRun | None,
    checkpoint: Path | None = None,
    learner_threads: int | None = None,
) -> _OpenRun:
    """Everything of a start or resume before the first round: the run built (from its newest
    checkpoint, or `checkpoint`), its run dir's files checked, then cleaned or created, the
    command recorded."""
    checkpoint_state = None
    if stored is not None:
        latest = checkpoint or latest_checkpoint(run_dir / "checkpoints")
        if latest is None:
            raise UserError(
                f"cannot resume: {run_dir / 'checkpoints'} holds no checkpoint (the run stopped "
                "before its first one); delete the run dir to start it again"
            )
        checkpoint_state = load_checkpoint(latest)  # UserError when corrupt
        if checkpoint_state.get("exported", False):
            raise UserError(
                f"cannot resume: {run_dir} is an exported policy (weights only, no replay "
                "buffers or optimiser state); train a new run with another --out"
            )
        task, profile, num_envs = stored.task, stored.profile, stored.num_envs
        eval_every, eval_episodes = stored_eval_options(run_dir, stored.config, config)
        if config.episodes < checkpoint_state["episodes"]:
            raise UserError(
                f"--episodes {config.episodes} is below the {checkpoint_state['episodes']} episodes "
                f"{run_dir} already has; give a larger total"
            )
    else:
        profile, task = resolve_profile(config, task)
        num_envs = config.num_envs if config.num_envs is not None else min(64, config.episodes)
        eval_every = config.eval_every
        eval_episodes = (
            None if eval_every is None else config.eval_episodes or DEFAULT_EVAL_EPISODES
        )

    torch.set_num_threads(config.num_threads)
    run = Run(
        task,
        config.algo,
        profile,
        config.seed,
        num_envs,
        config.learner_threads if learner_threads is None else learner_threads,
        config.physics_threads,
    )
    metrics_path, evals_path = run_dir / "metrics.csv", run_dir / EVALS_FILE
    validation = None
    if eval_every is not None and eval_episodes is not None:
        validation = Validation(
            task,
            flat=config.algo != "mhddpg",
            every=eval_every,
            episodes=eval_episodes,
            nthread=config.physics_threads,
        )
    if checkpoint_state is not None:
        run.load(checkpoint_state)  # UserError when it does not fit the config
        metrics_text = checked_metrics(metrics_path, run.episodes, METRIC_COLUMNS)
        evals_text = None
        if validation is not None:
            try:
                evals_text = checked_evals(evals_path, run.episodes)
            except UserError as exc:
                raise UserError(f"cannot resume: {exc}; restore it or delete it") from None
        # Everything is checked: from here on the run dir may change.
        for stray in stray_temp_files(run_dir):  # left by a writer that was killed
            stray.unlink(missing_ok=True)
        atomic_write_text(metrics_path, metrics_text)
        if evals_text is not None:
            atomic_write_text(evals_path, evals_text)
    else:
        record = {
            "task": task.to_dict(),
            "algo": config.algo,
            "profile": dataclasses.asdict(profile),
            "overrides": dict(config.overrides),
            "seed": config.seed,
            "num_envs": num_envs,
            "versions": _versions(),
            "flat": config.algo != "mhddpg",
            "episode_steps": task.episode_steps,
            "eval_every": eval_every,
            "eval_episodes": eval_episodes,
        }
        if config.seeds:  # trained batched with these seeds (`TrainConfig.seeds`)
            record["seeds_batched"] = list(config.seeds)
        if config.recipe is not None:
            record.update(recipe=config.recipe["name"], recipe_resolved=config.recipe)
        atomic_write_text(run_dir / "config.json", json.dumps(record, indent=2) + "\n")
        atomic_write_text(metrics_path, ",".join(METRIC_COLUMNS) + "\n")
        if validation is not None:
            atomic_write_text(evals_path, ",".join(EVAL_COLUMNS) + "\n")
        (run_dir / "checkpoints").mkdir(exist_ok=True)
    record_command(run_dir, config, run.episodes)
    return _OpenRun(run, config, run_dir, validation)


def stored_eval_options(
    run_dir: Path, stored: dict, config: TrainConfig
) -> tuple[int | None, int | None]:
    """A resumed run's eval_every and eval_episodes from its config.json (None, None for a run
    without evaluations); UserError when they are malformed or the config asks for others."""
    every, episodes = stored.get("eval_every"), stored.get("eval_episodes")
    invalid = f"cannot resume: {run_dir / 'config.json'} is not a valid run config: "
    check_eval_options(every, episodes, invalid)
    if (every is None) != (episodes is None):
        raise UserError(
            f"{invalid}eval_every {every!r} with eval_episodes {episodes!r} (both are set or "
            "both null)"
        )
    for flag, asked, value in (
        ("--eval-every", config.eval_every, every),
        ("--eval-episodes", config.eval_episodes, episodes),
    ):
        if asked is not None and asked != value:
            trained = f"{flag} {value}" if value is not None else f"no {flag}"
            raise UserError(f"cannot resume: {run_dir} was trained with {trained}, not {asked}")
    return every, episodes


def record_command(run_dir: Path, config: TrainConfig, from_episodes: int) -> None:
    """Append one line to the run dir's `commands.jsonl`: the command that trains it now (None
    for a library call), the episodes it starts from (0, or the checkpoint's on a resume) and
    the total it trains up to. Every start and resume of a run is one line, so that a results
    file can say which commands made a run dir."""
    entry = {
        "command": shlex.join(config.command) if config.command else None,
        "from_episodes": from_episodes,
        "episodes": config.episodes,
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    with (run_dir / COMMANDS_FILE).open("a") as out:
        out.write(json.dumps(entry) + "\n")


def _tensorboard(run_dir: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        return None
    return SummaryWriter(log_dir=str(run_dir / "tensorboard"))


def _write_all(handle, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[handle.write(view) :]


def _train_loop(opened: list[_OpenRun], config: TrainConfig, seeds: SeedRuns | None = None) -> None:
    """Play rounds until every run has `config.episodes`: one run's own rounds, or with
    `seeds` the batched rounds of all of them (their runs are `opened`'s, in order)."""
    from tqdm import tqdm

    runs = [item.run for item in opened]
    first = runs[0]
    label = f"{first.task.name} {first.algo}" + (f" x{len(runs)} seeds" if seeds else "")
    bar = tqdm(
        total=config.episodes,
        initial=first.episodes,
        disable=not config.progress,
        desc=label,
        unit="ep",
        dynamic_ncols=True,
    )
    logs = [_RunLog(item, config) for item in opened]
    last_checkpoint = time.monotonic()
    try:
        with contextlib.ExitStack() as files:
            for log in logs:
                log.open(files)
            while first.episodes < config.episodes:
                if first.pending_rows:  # a resume inside the last round: record its episodes
                    all_stats: list = [None] * len(runs)
                else:
                    start = time.perf_counter()
                    all_stats = seeds.play_round() if seeds is not None else [first.play_round()]
                    elapsed = time.perf_counter() - start
                    for run in runs:
                        run.wall_s += elapsed
                for log, stats in zip(logs, all_stats, strict=True):
                    log.record(stats)
                bar.update(logs[0].recorded)
                if all_stats[0] is not None:
                    success = float(np.mean([float(st["success"].mean()) for st in all_stats]))
                    ret = float(np.mean([float(st["return"].mean()) for st in all_stats]))
                    bar.set_postfix(success=f"{success:.2f}", ret=f"{ret:.1f}")
                overdue = time.monotonic() - last_checkpoint >= config.checkpoint_seconds
                evaluating = any(log.evaluation_due() for log in logs)
                saving = overdue or any(log.checkpoint_due() for log in logs)
                if seeds is not None and (evaluating or saving):
                    seeds.sync_learners()  # each run's lone learner, for its evaluation and file
                for log in logs:
                    log.evaluate()
                if saving:
                    for log in logs:
                        log.checkpoint()
                    last_checkpoint = time.monotonic()
    finally:
        bar.close()
        for log in logs:
            log.close()


class _RunLog:
    """One run's files while it trains: metrics.csv and evals.csv rows (unbuffered appends, one
    write() of whole lines per round: a kill leaves at most a torn last line, past the last
    checkpoint, which a resume drops), TensorBoard, its evaluations and checkpoints."""

    def __init__(self, opened: _OpenRun, config: TrainConfig) -> None:
        self.run, self.run_dir, self.validation = opened.run, opened.run_dir, opened.validation
        self.config = config
        self.writer = _tensorboard(self.run_dir)
        self.every = config.checkpoint_every
        self.next_checkpoint = (self.run.episodes // self.every + 1) * self.every
        self.metrics_file = self.evals_file = None
        self.recorded = 0
        """Episodes the last `record` wrote."""
        self.last_stats: dict | None = None
        if self.validation is not None:
            self.validation.start(self.run.episodes)

    def open(self, files: contextlib.ExitStack) -> None:
        self.metrics_file = files.enter_context(
            (self.run_dir / "metrics.csv").open("ab", buffering=0)
        )
        if self.validation is not None:
            self.evals_file = files.enter_context(
                (self.run_dir / EVALS_FILE).open("ab", buffering=0)
            )

    def record(self, stats: dict | None) -> None:
        """The metrics rows of a round (`stats`; None: the rows a resume had pending)."""
        run, total = self.run, self.config.episodes
        if stats is None:
            lines = run.pending_rows[: total - run.episodes]
            run.pending_rows = run.pending_rows[len(lines) :]
        else:
            lines = []
            for b in range(run.env.num_envs):
                row = [str(run.episodes + b + 1), str(run.learning.env_steps)]
                row += [f"{float(stats[k][b]):.6g}" for k in STAT_KEYS]
                lines.append(",".join(row + [f"{run.wall_s:.3f}"]) + "\n")
            keep = min(run.env.num_envs, total - run.episodes)
            lines, run.pending_rows = lines[:keep], lines[keep:]
        _write_all(self.metrics_file, "".join(lines).encode())
        run.episodes += len(lines)
        self.recorded = len(lines)
        if self.writer is not None and stats is not None:
            self.writer.add_scalar("perf/return", float(stats["return"].mean()), run.episodes)
            self.writer.add_scalar("perf/success", float(stats["success"].mean()), run.episodes)
            for key, value in run.learning.last_stats.items():
                self.writer.add_scalar(key, value, run.episodes)

    def evaluation_due(self) -> bool:
        return self.validation is not None and self.validation.due(self.run.episodes)

    def checkpoint_due(self) -> bool:
        return (
            self.run.episodes >= self.next_checkpoint or self.run.episodes >= self.config.episodes
        )

    def evaluate(self) -> None:
        """Evaluate on the validation episodes if due (its own env and clock: the training's
        state and wall_s are untouched)."""
        if not self.evaluation_due():
            return
        run = self.run
        evaluation = self.validation.evaluate(
            run.learner, episode=run.episodes, env_steps=run.learning.env_steps, wall_s=run.wall_s
        )
        _write_all(self.evals_file, eval_line(evaluation).encode())
        if self.writer is not None:
            for key in ("success_rate", "coverage", "return_mean"):
                self.writer.add_scalar(f"eval/{key}", evaluation[key], run.episodes)

    def checkpoint(self) -> None:
        """Write a checkpoint, its metrics and evaluation rows on disk before it."""
        os.fsync(self.metrics_file.fileno())
        if self.evals_file is not None:
            os.fsync(self.evals_file.fileno())
        save_checkpoint(self.run_dir / "checkpoints", self.run.episodes, self.run.state())
        self.next_checkpoint = (self.run.episodes // self.every + 1) * self.every

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def train_seeds(config: TrainConfig, task: TaskSpec) -> list[Path]:
    """`train --seeds`: every seed's run dir checked and locked, the runs opened, then trained
    together (`TrainConfig.seeds`). A resume continues every seed from the newest checkpoint
    they all have, so that they stay in step."""
    configs = [
        dataclasses.replace(
            config,
            seed=seed,
            out=None if config.out is None else Path(config.out) / f"s{seed}",
        )
        for seed in config.seeds
    ]
    prepared = [prepare_run_dir(c, task) for c in configs]  # every check before any write
    checkpoints = [None] * len(configs)
    if config.resume:
        checkpoints = common_checkpoints([run_dir for run_dir, _ in prepared])
    created = []
    with contextlib.ExitStack() as locks:
        try:
            for run_dir, stored in prepared:
                if stored is None and not run_dir.exists():
                    run_dir.mkdir(parents=True)
                    created.append(run_dir)
                locks.enter_context(exclusive(run_dir))
                if stored is None and (run_dir / "config.json").exists():
                    raise UserError(f"run dir {run_dir} was started meanwhile by another process")
        except BaseException:
            for run_dir in created:  # a refusal before anything was written leaves no dirs
                with contextlib.suppress(OSError):
                    run_dir.rmdir()
            raise
        opened = [
            _open_run(c, task, run_dir, stored, checkpoint, learner_threads=1)
            for c, (run_dir, stored), checkpoint in zip(configs, prepared, checkpoints, strict=True)
        ]
        episodes = {item.run.episodes for item in opened}
        if len(episodes) != 1:
            raise UserError(
                f"cannot resume the seeds together: they are at {sorted(episodes)} episodes"
            )
        seeds = SeedRuns([item.run for item in opened], config.learner_threads)
        try:
            _train_loop(opened, config, seeds)
        finally:
            seeds.learner.close()
    return [run_dir for run_dir, _ in prepared]


def common_checkpoints(run_dirs: list[Path]) -> list[Path | None]:
    """Each run dir's checkpoint at the most episodes that all of them have one for (a kill
    between the seeds' checkpoint writes leaves one seed a checkpoint ahead); all None when
    some run dir has none (the resume then refuses, as a lone one does)."""
    found = []
    for run_dir in run_dirs:
        directory = run_dir / "checkpoints"
        found.append({p.name: p for p in directory.glob("ckpt_*.pt")} if directory.is_dir() else {})
    shared = set.intersection(*(set(names) for names in found))
    if not shared:
        if any(found):
            raise UserError(
                "cannot resume the seeds together: their run dirs share no checkpoint "
                f"({', '.join(str(d) for d in run_dirs)})"
            )
        return [None] * len(run_dirs)
    name = max(shared)
    return [items[name] for items in found]
