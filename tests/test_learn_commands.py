"""`mh-mujoco train / eval RUN_DIR / plot` end to end through the CLI's main()."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from mh_mujoco.cli import main
from mh_mujoco.evaluate import run_episodes, summarise
from mh_mujoco.learn.policy import load_run_policy

TASK_FILE = """
from mh_mujoco.task import LevelSpec, TaskSpec

TASK = TaskSpec(
    name="cli_tiny", arena="low", num_robots=2, num_goals=2,
    levels=(LevelSpec(sensitivity=5.0, horizon=3), LevelSpec(sensitivity=30.0, horizon=2)),
)
"""


@pytest.fixture()
def task_file(tmp_path):
    path = tmp_path / "cli_tiny.py"
    path.write_text(TASK_FILE)
    return path


def train_args(task_file, out, *extra, episodes=4, algo="mhddpg"):
    return [
        "train",
        str(task_file),
        "--algo",
        algo,
        "--episodes",
        str(episodes),
        "--num-envs",
        "2",
        "--out",
        str(out),
        "--no-progress",
        *extra,
    ]


def _metrics(run_dir) -> dict[str, np.ndarray]:
    with (run_dir / "metrics.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def test_train_then_resume_then_eval(task_file, tmp_path, capsys):
    """Training writes one metrics row per episode and checkpoints; `eval` reports the figures
    of the latest checkpoint's policy on the asked-for episodes, and writes them to eval.json."""
    out = tmp_path / "run"
    assert main(train_args(task_file, out)) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert main(train_args(task_file, out, "--resume", episodes=6)) == 0
    capsys.readouterr()
    np.testing.assert_array_equal(_metrics(out)["episode"], np.arange(1, 7))
    checkpoints = sorted(p.name for p in (out / "checkpoints").glob("ckpt_*.pt"))
    assert checkpoints[-1] == "ckpt_000000006.pt"
    assert main(["eval", str(out), "--episodes", "3", "--seed", "5", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    loaded = load_run_policy(out, num_envs=3, seed=5)
    episodes = run_episodes(loaded.env, loaded.policy, 3, 5)
    assert len(episodes["return"]) == 3
    expected = summarise(episodes) | {
        "seed": 5,
        "task": "cli_tiny",
        "algo": "mhddpg",
        "checkpoint": "ckpt_000000006.pt",
        "trained_episodes": 6,
    }
    assert result == expected
    assert json.loads((out / "eval.json").read_text()) == expected


def test_plot_draws_each_groups_curves(task_file, tmp_path, capsys, monkeypatch):
    """Two MH-DDPG seeds (of 6 and 4 episodes) and one MADDPG run: one line per (task, algo)
    on each of the three panels, the seeds' mean over their common episodes with a min-max
    band, written as a 1800 x 480 PNG in which each line's colour is drawn."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgb
    from matplotlib.image import imread

    runs = {"mh0": ("mhddpg", 0, 6), "mh1": ("mhddpg", 1, 4), "ma0": ("maddpg", 0, 4)}
    for name, (algo, seed, episodes) in runs.items():
        args = train_args(
            task_file, tmp_path / name, "--seed", str(seed), episodes=episodes, algo=algo
        )
        assert main(args) == 0
    metrics = {name: _metrics(tmp_path / name) for name in runs}
    assert not np.array_equal(metrics["mh0"]["return"][:4], metrics["mh1"]["return"][:4])
    figures = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: (figures.append(fig), close(fig)))
    png = tmp_path / "curves.png"
    assert main(["plot", *(str(tmp_path / n) for n in runs), "--out", str(png)]) == 0
    assert capsys.readouterr().out.strip().endswith(str(png))
    (figure,) = figures
    assert len(figure.axes) == 3
    mh = {k: np.stack([metrics["mh0"][k][:4], metrics["mh1"][k][:4]]) for k in metrics["mh0"]}
    for axis, key, title in zip(
        figure.axes,
        ("return", "coverage", "success"),
        ("episode return", "coverage", "success rate"),
        strict=True,
    ):
        assert axis.get_title().startswith(title)
        lines = {line.get_label(): line for line in axis.get_lines()}
        assert set(lines) == {"maddpg (cli_tiny, 1 seed)", "mhddpg (cli_tiny, 2 seeds)"}
        maddpg, mhddpg = lines["maddpg (cli_tiny, 1 seed)"], lines["mhddpg (cli_tiny, 2 seeds)"]
        # under 25 episodes the moving average is over 1 episode: the curves are the metrics
        np.testing.assert_allclose(maddpg.get_xdata(), metrics["ma0"]["episode"])
        np.testing.assert_allclose(maddpg.get_ydata(), metrics["ma0"][key])
        np.testing.assert_allclose(mhddpg.get_xdata(), [1, 2, 3, 4])  # cut to the shorter seed
        np.testing.assert_allclose(mhddpg.get_ydata(), mh[key].mean(axis=0))
        (band,) = axis.collections  # only the group of two seeds has a band
        vertices = band.get_paths()[0].vertices
        assert vertices[:, 1].min() == pytest.approx(mh[key].min())
        assert vertices[:, 1].max() == pytest.approx(mh[key].max())
    header = png.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n"
    assert (int.from_bytes(header[16:20], "big"), int.from_bytes(header[20:24], "big")) == (
        1800,
        480,
    )
    pixels = imread(png)[..., :3]
    for line in (maddpg, mhddpg):
        near = np.abs(pixels - np.array(to_rgb(line.get_color()))).max(axis=-1) < 0.05
        assert near.sum() > 500, line.get_label()  # drawn (a legend entry alone is ~30 px)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algo", "ppo"], "unknown algorithm"),
        (["--profile", "nope"], "unknown profile"),
        (["--episodes", "0"], "--episodes"),
        (["--num-envs", "-1"], "--num-envs"),
        (["--resume"], "not a run dir"),
    ],
)
def test_user_mistakes_exit_2_with_one_error_line(task_file, tmp_path, capsys, extra, message):
    assert main(train_args(task_file, tmp_path / "run", *extra)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_existing_run_dir_is_refused_and_untouched(task_file, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(train_args(task_file, out)) == 0
    before = (out / "metrics.csv").read_bytes()
    assert main(train_args(task_file, out)) == 2
    assert "already exists" in capsys.readouterr().err
    assert (out / "metrics.csv").read_bytes() == before


def test_plot_and_eval_of_unknown_run_dir(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope"), "--out", str(tmp_path / "x.png")]) == 2
    assert "not a run dir" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_help_names_match_the_learners_and_the_parser_does_not_import_torch():
    import subprocess
    import sys

    from mh_mujoco.learn.commands import ALGORITHM_NAMES, PROFILE_NAMES
    from mh_mujoco.learn.maddpg import PROFILES
    from mh_mujoco.learn.mhddpg import ALGORITHMS

    assert ALGORITHM_NAMES == ALGORITHMS and PROFILE_NAMES == tuple(PROFILES)
    code = "import sys; from mh_mujoco.cli import build_parser; build_parser(); print('torch' in sys.modules)"
    assert (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        == "False"
    )
