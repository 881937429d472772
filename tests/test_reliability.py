"""Reliability of training runs: a real SIGKILL (during training and during a checkpoint write)
then `--resume`; a battery of bad inputs that must exit 2 with one `error:` line and leave the
run dir byte-identical; the same seed giving the same figures in two processes.

Subprocesses get generous timeouts and nothing here asserts on timing (a loaded 2-core machine).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from mh_mujoco.cli import main

TIMEOUT = 300
TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="rel_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""
OTHER_TASK_FILE = TASK_FILE.replace("rel_tiny", "rel_other").replace("num_robots=2", "num_robots=3")


def cli_env() -> dict:
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    env["PYTHONHASHSEED"] = "0"
    return env


def run_cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run(
        [sys.executable, "-m", "mh_mujoco.cli", *args],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        env=cli_env(),
    )
    if check:
        assert done.returncode == 0, done.stderr
    return done


def train_args(task: str, out: Path, episodes: int, *extra: str, algo: str = "maddpg") -> list:
    return [
        "train",
        task,
        "--algo",
        algo,
        "--episodes",
        str(episodes),
        "--num-envs",
        "16",
        "--seed",
        "5",
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]


def metric_rows(run_dir: Path) -> list[dict]:
    with (run_dir / "metrics.csv").open(newline="") as handle:
        return list(csv.DictReader(handle))


def without_wall(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in rows]


def checkpoint_episodes(run_dir: Path) -> list[int]:
    return sorted(int(p.stem.split("_")[1]) for p in (run_dir / "checkpoints").glob("ckpt_*.pt"))


def temp_files(run_dir: Path) -> list[Path]:
    return [p for p in run_dir.rglob("*") if ".tmp" in p.name]


def snapshot(root: Path) -> dict[str, str]:
    """Every path under root -> sha256 of its bytes ('dir' for a directory)."""
    if not root.exists():
        return {}
    out = {}
    for path in sorted(root.rglob("*")):
        key = str(path.relative_to(root))
        out[key] = "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def assert_complete_run(run_dir: Path, episodes: int) -> None:
    assert [int(r["episode"]) for r in metric_rows(run_dir)] == list(range(1, episodes + 1))
    json.loads((run_dir / "config.json").read_text())
    assert checkpoint_episodes(run_dir)[-1] == episodes
    for path in (run_dir / "checkpoints").glob("*.pt"):
        state = torch.load(path, map_location="cpu", weights_only=True)
        assert state["format"] == 1 and state["episodes"] == int(path.stem.split("_")[1])
    assert not temp_files(run_dir)


def wait_for(predicate, process: subprocess.Popen, what: str, timeout: float = TIMEOUT) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if process.poll() is not None:
            raise AssertionError(
                f"the run ended (status {process.returncode}) before {what}: "
                + process.stderr.read().decode(errors="replace")[-2000:]
            )
        if time.monotonic() > deadline:
            process.kill()
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


# -- a real SIGKILL --------------------------------------------------------------------------
def _train_until_killed(args: list[str], out: Path, past: int) -> None:
    """Run `mh-mujoco train ARGS`, SIGKILL it once metrics.csv holds rows past a checkpoint
    of at least `past` episodes."""
    process = subprocess.Popen(
        [sys.executable, "-m", "mh_mujoco.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=cli_env(),
    )
    try:

        def rows_past_a_checkpoint() -> bool:
            done = checkpoint_episodes(out) if (out / "checkpoints").is_dir() else []
            if not done or done[-1] < past:
                return False
            return (out / "metrics.csv").read_text().count("\n") - 1 > done[-1]

        wait_for(rows_past_a_checkpoint, process, "rows past a checkpoint")
        process.send_signal(signal.SIGKILL)
        assert process.wait(timeout=60) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        process.stderr.close()


def test_sigkill_during_training_then_resume_continues_exactly(tmp_path):
    total = 480
    out = tmp_path / "run"
    args = train_args("spread_low", out, total, "--checkpoint-every", "32")
    _train_until_killed(args, out, past=64)
    config_before = (out / "config.json").read_bytes()
    kept = checkpoint_episodes(out)
    assert kept and kept[-1] < total  # killed before the end
    rows_before = metric_rows(out)[: kept[-1]]
    assert [int(r["episode"]) for r in rows_before] == list(range(1, kept[-1] + 1))

    # the resumed run is killed in turn, past a later checkpoint, and resumed again
    _train_until_killed([*args, "--resume"], out, past=kept[-1] + 64)
    assert checkpoint_episodes(out)[-1] < total
    run_cli(*args, "--resume")
    assert (out / "config.json").read_bytes() == config_before
    assert_complete_run(out, total)
    rows = metric_rows(out)
    assert rows[: kept[-1]] == rows_before  # the checkpointed episodes' rows are kept as they were

    # the same seed trained straight through gives the same episodes (checkpoints fall on
    # round boundaries, so the resumed run replays exactly the rounds the kill lost)
    straight = tmp_path / "straight"
    run_cli(*train_args("spread_low", straight, total, "--checkpoint-every", "32"))
    assert without_wall(metric_rows(straight)) == without_wall(rows)


KILL_IN_SAVE = """
import io, os, signal, sys
import torch
from mh_mujoco.cli import main

real_save, calls = torch.save, [0]

def save(obj, handle, *args, **kwargs):
    calls[0] += 1
    if calls[0] == int(os.environ["KILL_AT_SAVE"]):
        data = io.BytesIO()
        real_save(obj, data, *args, **kwargs)
        handle.write(data.getvalue()[: len(data.getvalue()) // 2])
        handle.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    return real_save(obj, handle, *args, **kwargs)

torch.save = save
sys.exit(main(sys.argv[1:]))
"""


def test_sigkill_while_writing_a_checkpoint_leaves_the_previous_one_valid(tmp_path):
    out = tmp_path / "run"
    args = train_args("spread_low", out, 96, "--checkpoint-every", "16")
    env = cli_env() | {"KILL_AT_SAVE": "3"}
    done = subprocess.run(
        [sys.executable, "-c", KILL_IN_SAVE, *args],
        capture_output=True,
        timeout=TIMEOUT,
        env=env,
    )
    assert done.returncode == -signal.SIGKILL, done.stderr.decode(errors="replace")
    assert checkpoint_episodes(out) == [16, 32]  # the third (48) never replaced anything
    stray = temp_files(out)
    assert len(stray) == 1 and stray[0].parent.name == "checkpoints"  # the torn write
    assert stray[0].stat().st_size > 0
    run_cli(*args, "--resume")
    assert_complete_run(out, 96)
    straight = tmp_path / "straight"
    run_cli(*train_args("spread_low", straight, 96, "--checkpoint-every", "16"))
    assert without_wall(metric_rows(straight)) == without_wall(metric_rows(out))


# -- bad input: exit 2, one error line, nothing changed --------------------------------------
@pytest.fixture(scope="module")
def task_files(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("tasks")
    (root / "rel_tiny.py").write_text(TASK_FILE)
    (root / "rel_other.py").write_text(OTHER_TASK_FILE)
    return root / "rel_tiny.py", root / "rel_other.py"


def tiny_args(task: Path, out: Path, episodes: int = 8, *extra: str, algo="maddpg") -> list:
    return [
        "train",
        str(task),
        "--algo",
        algo,
        "--episodes",
        str(episodes),
        "--num-envs",
        "4",
        "--seed",
        "1",
        "--update-every",
        "8",
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]


@pytest.fixture(scope="module")
def trained(task_files, tmp_path_factory) -> dict[str, Path]:
    """Finished tiny runs: the maddpg run under test, and donors of foreign checkpoints."""
    root = tmp_path_factory.mktemp("runs")
    tiny, other = task_files
    runs = {
        "run": (tiny, "maddpg"),
        "ddpg": (tiny, "ddpg"),
        "other_task": (other, "maddpg"),
    }
    for name, (task, algo) in runs.items():
        assert main(tiny_args(task, root / name, algo=algo)) == 0
    return {name: root / name for name in runs}


def call_main(args: list[str], capsys) -> tuple[int, str]:
    capsys.readouterr()
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    return code, capsys.readouterr().err


def assert_refused(args, capsys, root: Path, message: str) -> None:
    before = snapshot(root)
    code, err = call_main(args, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert message in lines[0], lines[0]
    assert "Traceback" not in err
    assert snapshot(root) == before


def latest(run_dir: Path) -> Path:
    return sorted((run_dir / "checkpoints").glob("ckpt_*.pt"))[-1]


def _truncate(run_dir, trained):
    path = latest(run_dir)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _empty(run_dir, trained):
    latest(run_dir).write_bytes(b"")


def _random_bytes(run_dir, trained):
    latest(run_dir).write_bytes(os.urandom(4096))


def _zip_not_torch(run_dir, trained):
    import zipfile

    with zipfile.ZipFile(latest(run_dir), "w") as zf:
        zf.writestr("hello.txt", "not a checkpoint")


def _pickled_object(run_dir, trained):
    from pathlib import PurePosixPath

    torch.save({"format": 1, "evil": PurePosixPath("/etc/passwd")}, latest(run_dir))


def _other_format(run_dir, trained):
    torch.save({"format": 99, "episodes": 8}, latest(run_dir))


def _tensor_only(run_dir, trained):
    torch.save(torch.zeros(3), latest(run_dir))


def _other_algo(run_dir, trained):
    shutil.copyfile(latest(trained["ddpg"]), latest(run_dir))


def _other_task(run_dir, trained):
    shutil.copyfile(latest(trained["other_task"]), latest(run_dir))


def _config_truncated(run_dir, trained):
    path = run_dir / "config.json"
    path.write_bytes(path.read_bytes()[:50])


def _config_list(run_dir, trained):
    (run_dir / "config.json").write_text("[1, 2]\n")


def _config_no_task(run_dir, trained):
    config = json.loads((run_dir / "config.json").read_text())
    del config["task"]
    (run_dir / "config.json").write_text(json.dumps(config))


def _metrics_lost_rows(run_dir, trained):
    path = run_dir / "metrics.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:3] + lines[5:]) + "\n")


def _no_checkpoints(run_dir, trained):
    for path in (run_dir / "checkpoints").glob("*.pt"):
        path.unlink()


CORRUPTIONS = {
    "truncated checkpoint": (_truncate, "corrupt or truncated"),
    "empty checkpoint": (_empty, "corrupt or truncated"),
    "random bytes": (_random_bytes, "corrupt or truncated"),
    "a zip that is no checkpoint": (_zip_not_torch, "corrupt or truncated"),
    "a pickled object": (_pickled_object, "corrupt or truncated"),
    "another format": (_other_format, "not an mh_mujoco checkpoint"),
    "a bare tensor": (_tensor_only, "not an mh_mujoco checkpoint"),
    "another algorithm's checkpoint": (_other_algo, "does not match"),
    "another task's checkpoint": (_other_task, "does not match"),
    "truncated config.json": (_config_truncated, "not valid JSON"),
    "config.json a list": (_config_list, "not a valid run config: it is not a JSON object"),
    "config.json without task": (_config_no_task, "not a valid run config: it lacks task"),
    "metrics.csv lost rows": (_metrics_lost_rows, "lacks 2 of the 8 episodes"),
    "no checkpoint": (_no_checkpoints, "no checkpoint"),
}


@pytest.mark.parametrize("case", list(CORRUPTIONS))
def test_resuming_a_damaged_run_is_refused_and_changes_nothing(
    case, trained, task_files, tmp_path, capsys
):
    damage, message = CORRUPTIONS[case]
    run_dir = tmp_path / "run"
    shutil.copytree(trained["run"], run_dir)
    damage(run_dir, trained)
    assert_refused(tiny_args(task_files[0], run_dir, 12, "--resume"), capsys, tmp_path, message)


EVAL_CASES = [c for c in CORRUPTIONS if "metrics" not in c]


@pytest.mark.parametrize("case", EVAL_CASES)
def test_evaluating_a_damaged_run_is_refused_and_changes_nothing(case, trained, tmp_path, capsys):
    damage, message = CORRUPTIONS[case]
    run_dir = tmp_path / "run"
    shutil.copytree(trained["run"], run_dir)
    damage(run_dir, trained)
    if "config.json" in case:
        message = "not a valid run config"
    assert_refused(["eval", str(run_dir), "--episodes", "2"], capsys, tmp_path, message)
    assert not (run_dir / "eval.json").exists()


def test_eval_bad_flags_are_refused_and_change_nothing(trained, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(trained["run"], run_dir)
    for flags, message in (
        (["--seed", "-1"], "argument --seed: expected a seed (an integer >= 0)"),
        (["--episodes", "0"], "--episodes"),
        (["--episodes", "x"], "--episodes"),
        (["--policy", "random"], "--policy applies to a TASK"),
    ):
        assert_refused(["eval", str(run_dir), *flags], capsys, tmp_path, message)
    assert not (run_dir / "eval.json").exists()


BAD_FLAGS = {
    "--episodes 0": (["--episodes", "0"], "--episodes"),
    "--episodes -3": (["--episodes", "-3"], "--episodes"),
    "--episodes abc": (["--episodes", "abc"], "--episodes"),
    "--seed -1": (["--seed", "-1"], "--seed must be a non-negative integer"),
    "--num-envs -1": (["--num-envs", "-1"], "--num-envs"),
    "--num-envs 0": (["--num-envs", "0"], "--num-envs"),
    "--algo ppo": (["--algo", "ppo"], "unknown algorithm 'ppo'; valid: ddpg, maddpg, mhddpg"),
    "--profile nope": (["--profile", "nope"], "unknown profile 'nope'; valid: paper"),
    "--checkpoint-every 0": (["--checkpoint-every", "0"], "--checkpoint-every"),
    "--update-every 0": (["--update-every", "0"], "--update-every"),
    "unknown task": (["__task__", "no_such_task"], "no_such_task"),
    "unknown flag": (["--frobnicate"], "--frobnicate"),
}


def _apply(args: list[str], change: list[str]) -> list[str]:
    args = list(args)
    if change[0] == "__task__":
        args[1] = change[1]
        return args
    if change[0] in args:
        args[args.index(change[0]) + 1] = change[1]
        return args
    return args + change


@pytest.mark.parametrize("case", list(BAD_FLAGS))
@pytest.mark.parametrize("target", ["new", "existing", "resume"])
def test_bad_flags_are_refused_and_change_nothing(
    case, target, trained, task_files, tmp_path, capsys
):
    change, message = BAD_FLAGS[case]
    run_dir = tmp_path / "run"
    extra: list[str] = []
    if target != "new":
        shutil.copytree(trained["run"], run_dir)
    if target == "resume":
        extra = ["--resume"]
    args = _apply(tiny_args(task_files[0], run_dir, 12, *extra), change)
    assert_refused(args, capsys, tmp_path, message)
    if target == "new":
        assert not run_dir.exists()


def test_run_dir_refusals_change_nothing(trained, task_files, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(trained["run"], run_dir)
    tiny = task_files[0]
    assert_refused(tiny_args(tiny, run_dir, 12), capsys, tmp_path, "already exists; pass --resume")
    assert_refused(tiny_args(tiny, run_dir, 4, "--resume"), capsys, tmp_path, "below the 8")
    assert_refused(
        [*tiny_args(tiny, run_dir, 12, "--resume"), "--seed", "2"], capsys, tmp_path, "--seed 1"
    )
    assert_refused(
        tiny_args(tiny, run_dir, 12, "--resume", algo="ddpg"), capsys, tmp_path, "--algo maddpg"
    )
    assert_refused(
        tiny_args(task_files[1], run_dir, 12, "--resume"), capsys, tmp_path, "'rel_tiny'"
    )
    (tmp_path / "afile").write_text("x")
    assert_refused(tiny_args(tiny, tmp_path / "afile", 12), capsys, tmp_path, "already exists")
    assert_refused(tiny_args(tiny, tmp_path / "nope", 12, "--resume"), capsys, tmp_path, "not a")


def test_resume_ignores_and_removes_stray_temp_files(trained, task_files, tmp_path, capsys):
    run_dir = tmp_path / "run"
    shutil.copytree(trained["run"], run_dir)
    good = latest(run_dir)
    (good.parent / f".ckpt_000000012.pt.tmp{os.getpid()}").write_bytes(good.read_bytes()[:100])
    (run_dir / ".metrics.csv.tmp77").write_text("episode\n")
    assert main(tiny_args(task_files[0], run_dir, 12, "--resume")) == 0
    assert_complete_run(run_dir, 12)


# -- determinism -----------------------------------------------------------------------------
def test_same_seed_same_training_metrics_and_weights_in_two_processes(tmp_path):
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        run_cli(*train_args("spread_low", out, 64))
        runs.append(out)
    a, b = (metric_rows(r) for r in runs)
    assert len(a) == 64 and without_wall(a) == without_wall(b)
    state_a, state_b = (torch.load(latest(r), weights_only=True) for r in runs)
    assert state_a["counters"] == state_b["counters"] and max(state_a["counters"]["updates"]) > 0
    for key, value in state_a["learner"]["model"].items():
        assert torch.equal(value, state_b["learner"]["model"][key]), key


def test_same_seed_same_eval_figures_in_two_processes(trained, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(trained["run"], run_dir)
    figures = [
        json.loads(run_cli("eval", str(run_dir), "--episodes", "6", "--seed", "4", "--json").stdout)
        for _ in range(2)
    ]
    assert figures[0] == figures[1]
    assert figures[0]["episodes"] == 6 and figures[0]["seed"] == 4
    other = json.loads(
        run_cli("eval", str(run_dir), "--episodes", "6", "--seed", "5", "--json").stdout
    )
    assert other["return_mean"] != figures[0]["return_mean"]  # the seed matters
    scripted = [
        run_cli("eval", "spread_low", "--policy", "random", "--episodes", "4", "--json").stdout
        for _ in range(2)
    ]
    assert scripted[0] == scripted[1]


def test_a_second_trainer_on_a_live_run_dir_is_refused(tmp_path):
    out = tmp_path / "run"
    args = train_args("spread_low", out, 100_000, "--checkpoint-every", "16")
    process = subprocess.Popen(
        [sys.executable, "-m", "mh_mujoco.cli", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=cli_env(),
    )
    try:
        wait_for(
            lambda: (out / "checkpoints").is_dir() and checkpoint_episodes(out),
            process,
            "a first checkpoint",
        )
        second = run_cli(*args, "--resume", check=False)
        assert second.returncode == 2, second.stderr
        assert second.stderr.count("\n") == 1
        assert second.stderr.startswith("error: ") and "another process" in second.stderr
        assert process.poll() is None  # the first one goes on
    finally:
        process.kill()
        process.wait()
        process.stderr.close()
    done = checkpoint_episodes(out)[-1]  # the kill released the lock
    run_cli(*train_args("spread_low", out, done + 32, "--checkpoint-every", "16", "--resume"))
    assert_complete_run(out, done + 32)


def test_a_failed_checkpoint_write_is_a_user_error_and_loses_nothing(tmp_path, monkeypatch):
    import errno

    import mh_mujoco.learn.trainer as trainer
    from mh_mujoco.errors import UserError
    from mh_mujoco.learn.trainer import TrainConfig, train

    config = dict(
        task=str(Path(__file__).parents[1] / "tasks" / "spread.py") + ":spread_low",
        algo="ddpg",
        num_envs=4,
        out=tmp_path / "run",
        seed=2,
        update_every=8,
        learning_starts=16,
        batch_size=16,
        checkpoint_every=4,
        progress=False,
    )
    real_save, calls = torch.save, []

    def full_disk(obj, handle, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            handle.write(b"PK\x03\x04partial")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(obj, handle, *args, **kwargs)

    monkeypatch.setattr(trainer.torch, "save", full_disk)
    with pytest.raises(UserError, match="cannot write .*No space left on device"):
        train(TrainConfig(episodes=12, **config))
    monkeypatch.setattr(trainer.torch, "save", real_save)
    run_dir = tmp_path / "run"
    assert checkpoint_episodes(run_dir) == [4] and not temp_files(run_dir)
    train(TrainConfig(episodes=12, resume=True, **config))
    assert_complete_run(run_dir, 12)
