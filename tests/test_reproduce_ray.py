"""tools/reproduce.py --ray: the sweep's cells as tasks on local Ray, kill-safe, the same table.

The slow test runs a tiny sweep (2 cells, 96 episodes each) three times: once on this machine
without Ray (the uninterrupted reference), once on local Ray where one cell's trainer is killed
(Ray reruns the cell, which resumes from its checkpoint) and then the driver itself is killed
mid-run, and once more with the same command, which finishes the rest without redoing a
finished cell. The gathered results file must equal the reference's but for the wall times,
the command lines and the record of which cells were resumed. (With every cell finished Ray is
not started at all: tests/test_reproduce.py checks that nothing is redone then.)
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import require_extra

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "reproduce.py"
CELLS = [
    "--tasks",
    "spread_low",
    "--algos",
    "ddpg",
    "--seeds",
    "0,1",
    "--episodes",
    "96",
    "--num-envs",
    "4",
    "--eval-episodes",
    "4",
    "--checkpoint-every",
    "8",
]


@pytest.fixture()
def ray():
    """Ray, which these tests run (missing: they skip, or fail under CI); the missing-Ray test
    fakes its absence and runs without it."""
    return require_extra("ray", "pip install 'mh_mujoco[ray]'")


def reproduce(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT, env=env
    )


def sweep(tmp_path: Path, name: str) -> list[str]:
    folder = tmp_path / name
    return [
        *CELLS,
        "--out",
        str(folder / "runs"),
        "--results",
        str(folder / "results.json"),
        "--plots",
        str(folder),
    ]


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--address", "127.0.0.1:6379"], "--address names a Ray cluster and needs --ray"),
        (["--ray", "--address", "nowhere"], "--address must be HOST:PORT, ray://HOST:PORT or auto"),
        (["--ray", "--address", "127.0.0.1:9"], "no Ray cluster at 127.0.0.1:9"),
        (
            ["--ray", "--address", "127.0.0.1:9", "--jobs", "4"],
            "--jobs sets the cells side by side",
        ),
        (["--ray", "--cpus-per-cell", "0"], "--cpus-per-cell must be a positive integer"),
        (["--ray", "--retries", "-1"], "--retries must be a non-negative integer"),
    ],
)
@pytest.mark.usefixtures("ray")
def test_bad_ray_flags_are_refused(args, expected, tmp_path):
    result = reproduce(*sweep(tmp_path, "bad"), *args)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert expected in result.stderr
    assert not (tmp_path / "bad" / "runs").exists()


def test_ray_missing_is_one_line(tmp_path):
    """Without the extra (here: a `ray` package on PYTHONPATH that fails to import, as an
    uninstalled one does), --ray says how to install it."""
    shadow = tmp_path / "shadow" / "ray"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("raise ImportError('No module named ray')\n")
    env = dict(os.environ, PYTHONPATH=str(shadow.parent))
    result = reproduce(*sweep(tmp_path, "noray"), "--ray", env=env)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert "--ray needs Ray: pip install 'mh_mujoco[ray]'" in result.stderr
    assert not (tmp_path / "noray" / "runs").exists()


def trainers(run_dir: Path) -> list[tuple[int, list[str]]]:
    """(pid, argv) of the live `mh-mujoco train` processes of `run_dir`."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            argv = (proc / "cmdline").read_bytes().decode().split("\0")
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if "train" in argv and str(run_dir) in argv and state != "Z":
            found.append((int(proc.name), argv))
    return found


def wait_for(condition, what: str, driver: subprocess.Popen, timeout: float = 300.0):
    # generous: Ray's start and a cell's first checkpoint took over 90 s on a loaded 2-core
    # machine; the condition is polled every 10 ms, so a long limit costs nothing when quick
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        if driver.poll() is not None:
            pytest.fail(f"the sweep ended (exit {driver.returncode}) before {what}")
        time.sleep(0.01)
    pytest.fail(f"timed out waiting for {what}")


def comparable(results: dict) -> dict:
    """The results file without what differs between runs of one protocol: wall times, the
    command lines and which cells were collected."""
    results = json.loads(json.dumps(results))
    for key in ("command", "trained_by", "collected", "collected_cells"):
        results["protocol"].pop(key, None)
    for section in [results.get("ablations", {}), results]:
        for task, algos in section.items():
            if task not in ("protocol", "references", "ablations"):
                for cell in algos.values():
                    del cell["train_wall_s_mean"]
    return results


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.usefixtures("ray")
def test_killed_cell_and_driver_resume_to_the_uninterrupted_table(tmp_path):
    local = reproduce(*sweep(tmp_path, "local"))
    assert local.returncode == 0, local.stderr
    expected = json.loads((tmp_path / "local" / "results.json").read_text())

    args = [*sweep(tmp_path, "ray"), "--ray", "--retries", "2"]
    # the scripted policies' evaluation is the driver's, with or without Ray: reuse its cache
    shutil.copytree(
        tmp_path / "local" / "runs" / "references", tmp_path / "ray" / "runs" / "references"
    )
    runs = tmp_path / "ray" / "runs" / "spread_low" / "ddpg"
    killed, other = runs / "s0", runs / "s1"
    with (
        (tmp_path / "driver.log").open("w") as output,
        subprocess.Popen(
            [sys.executable, str(SCRIPT), *args], cwd=ROOT, stdout=output, stderr=output
        ) as driver,
    ):
        try:
            # 1. a cell's trainer dies mid-run (after a checkpoint): Ray reruns the cell
            wait_for(
                lambda: list(killed.glob("checkpoints/ckpt_*.pt")), "a checkpoint of s0", driver
            )
            [(pid, argv)] = trainers(killed)
            assert "--resume" not in argv
            os.kill(pid, signal.SIGKILL)
            # 2. the rerun resumes it; the driver is killed once it has checkpointed again
            last = max(killed.glob("checkpoints/ckpt_*.pt"))
            wait_for(
                lambda: max(killed.glob("checkpoints/ckpt_*.pt")) > last,
                "s0's next checkpoint",
                driver,
            )
            assert not (killed / "eval.json").exists()
            os.kill(driver.pid, signal.SIGKILL)
            driver.wait(timeout=30)
        finally:
            if driver.poll() is None:
                driver.kill()
    # the kill took the trainers with it: nothing holds a run dir of the sweep
    end = time.monotonic() + 20
    while (trainers(killed) or trainers(other)) and time.monotonic() < end:
        time.sleep(0.2)
    assert not trainers(killed) and not trainers(other)
    assert not (killed / "eval.json").exists()
    finished = (other / "eval.json").exists()  # s1 may have finished before the driver's kill
    before = (other / "metrics.csv").read_bytes() if finished else b""

    rerun = reproduce(*args)  # the same command again finishes the sweep
    assert rerun.returncode == 0, rerun.stderr
    assert f"{2 - finished} cells on local Ray, 2 at a time" in rerun.stdout
    assert "spread_low   ddpg    seed 0:" in rerun.stdout
    if finished:  # a finished cell is never redone
        assert "seed 1:" not in rerun.stdout
        assert (other / "metrics.csv").read_bytes() == before
    assert "progress: " in rerun.stdout and " failed, " in rerun.stdout
    log = (tmp_path / "ray" / "runs" / "logs" / "spread_low_ddpg_s0.log").read_text()
    trains = [line for line in log.splitlines() if line.startswith("$ mh-mujoco train")]
    assert len(trains) == 3 and [("--resume" in line) for line in trains] == [False, True, True]
    results = json.loads((tmp_path / "ray" / "results.json").read_text())
    assert "--ray" in results["protocol"]["command"]
    # the killed cell was resumed twice: the file says it collected it, with its three commands
    assert results["protocol"]["collected"] is True
    assert "spread_low/ddpg/s0" in results["protocol"]["collected_cells"]
    commands = results["protocol"]["trained_by"]["spread_low/ddpg/s0"]
    assert [c["command"] for c in commands] == [line.removeprefix("$ ") for line in trains]
    assert commands[0]["from_episodes"] == 0 < commands[1]["from_episodes"]
    assert "collected" not in expected["protocol"]  # the uninterrupted run trained straight
    assert comparable(results) == comparable(expected)
