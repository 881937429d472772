"""BenchMARL's policies on the suite's episodes: an experiment's checkpoint reloaded and scored by
the project's evaluation (the same figures as its in-memory policy run on the env by hand, the
same twice), `tools/leaderboard.py run` training and scoring a benchmarl/<algo> cell, and bad
input (no checkpoint, another task) as one error line. CI-sized runs (240 frames)."""

from __future__ import annotations

import json
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require_extra
from leaderboard_tool import exit_code, load_tool

require_extra(
    "benchmarl", "make setup (the torchrl extra, then BenchMARL without its dependencies)"
)
import torch  # noqa: E402
from benchmarl.algorithms import IddpgConfig  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import ExplorationType, set_exploration_type  # noqa: E402

from mh_mujoco.benchmarl import MhMujocoTask  # noqa: E402
from mh_mujoco.benchmarl.score import main as score_main  # noqa: E402
from mh_mujoco.benchmarl.score import score_experiment  # noqa: E402
from mh_mujoco.env import make_env  # noqa: E402
from mh_mujoco.evaluate import EVAL_SEED, summarise  # noqa: E402
from mh_mujoco.leaderboard import on_protocol  # noqa: E402
from mh_mujoco.learn.nets import cartesian_features  # noqa: E402
from mh_mujoco.suite import FIGURES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TASK, EPISODES = "spread_low_nearest", 6
SMALL_OFF_POLICY = {  # 2 iterations of 120 frames (40-step episodes in 3 envs), 4 updates each
    "max_n_frames": 240,
    "off_policy_collected_frames_per_batch": 120,
    "off_policy_n_envs_per_worker": 3,
    "off_policy_n_optimizer_steps": 4,
    "off_policy_train_batch_size": 32,
}
SMALL_ON_POLICY = [  # the same for mappo through `run --benchmarl-set`
    "experiment.on_policy_collected_frames_per_batch=120",
    "experiment.on_policy_n_envs_per_worker=3",
    "experiment.on_policy_n_minibatch_iters=1",
    "experiment.on_policy_minibatch_size=60",
    "experiment.evaluation=False",
]


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err
    return err


def train(folder: Path, task) -> Experiment:
    """IDDPG trained for 240 frames on `task` (a BenchMARL TaskClass) through BenchMARL's
    Python API, its checkpoint at the end in `folder`."""
    config = ExperimentConfig.get_from_yaml()
    config.loggers, config.create_json, config.evaluation = [], False, False
    config.save_folder, config.checkpoint_at_end = str(folder), True
    config.exclude_buffer_from_checkpoint = True
    for key, value in SMALL_OFF_POLICY.items():
        setattr(config, key, value)
    experiment = Experiment(
        task=task,
        algorithm_config=IddpgConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=config,
    )
    experiment.run()
    return experiment


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Experiment, Path]:
    """IDDPG trained for 240 frames on the suite task, as its shipped YAML has it: (the
    experiment, as training left it in memory; its save folder)."""
    folder = tmp_path_factory.mktemp("benchmarl")
    return train(folder, MhMujocoTask[TASK.upper()].get_task()), folder


def by_hand(experiment: Experiment, episodes: int, *, cartesian: bool = False) -> dict:
    """`summarise`'s figures of the experiment's in-memory policy, without exploration, run on
    the task's flat env from the suite's first evaluation seed (one round); with `cartesian`,
    the observations get their Cartesian features."""
    env = make_env(TASK, num_envs=episodes, seed=EVAL_SEED, flat=True)
    env.reset(seed=EVAL_SEED)
    while True:
        obs = torch.as_tensor(env.observe(0), dtype=torch.float32)  # (B, N, D)
        obs = cartesian_features(obs) if cartesian else obs
        agents = TensorDict({"observation": obs}, batch_size=obs.shape[:2])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            out = experiment.policy(TensorDict({"agents": agents}, batch_size=obs.shape[:1]))
        step = env.step(out["agents", "action"].numpy().astype(np.float64))
        if step.episode_end:
            return summarise(step.episode)


def test_a_checkpoint_is_scored_on_the_suites_episodes_as_the_trained_policy_plays(
    trained, tmp_path
):
    experiment, folder = trained
    expected = by_hand(experiment, EPISODES)
    scored = score_experiment(folder, episodes=EPISODES)
    assert {key: scored[key] for key in expected} == expected
    assert expected["worst_goal_distance_median_m"] > 0.0 and expected["return_mean"] < 0.0
    assert score_experiment(folder, episodes=EPISODES) == scored  # deterministic
    assert scored["algorithm"] == "iddpg" and scored["training_seed"] == 0
    assert scored["frames"] == experiment.total_frames == 240
    assert scored["train_wall_s"] == pytest.approx(experiment.total_time)
    assert scored["changes_from_published"] == {
        f"experiment.{key}": value
        for key, value in SMALL_OFF_POLICY.items()
        if key != "max_n_frames"
    }

    tool, board = load_tool(), tmp_path / "leaderboard.json"
    argv = ["score", "--benchmarl", str(folder), "--eval-episodes", str(EPISODES)]
    assert tool.main([*argv, "--json", str(board)]) == 0
    cell = json.loads(board.read_text())[TASK]["benchmarl/iddpg"]
    assert cell["source"] == "benchmarl" and cell["seeds"] == 1 and cell["frames"] == 240
    assert cell["eval_episodes"] == EPISODES and cell["eval_seed"] == EVAL_SEED
    assert cell["per_seed"] == {key: [expected[key]] for key in FIGURES}
    assert cell["train_wall_s_mean"] == pytest.approx(experiment.total_time)
    assert cell["config"]["changes_from_published"] == scored["changes_from_published"]
    assert not on_protocol(TASK, cell)  # a changed configuration is shown, not aggregated


def test_a_policy_trained_with_cartesian_features_is_scored_on_them(tmp_path):
    """`task.cartesian_features=true`: the policy takes the wider observation, the scoring
    hands it the same (the suite's PettingZoo observations with their features appended), and
    the option is a change from the published configuration (not aggregated)."""
    shipped = MhMujocoTask[TASK.upper()].get_task().config
    task = MhMujocoTask[TASK.upper()].get_task({**shipped, "cartesian_features": True})
    experiment = train(tmp_path, task)
    width = experiment.observation_spec["agents", "observation"].shape[-1]
    d = make_env(TASK, num_envs=1, seed=0, flat=True).obs_dim(0)
    assert width == 2 * d - 4  # one (dx, dy) per (distance, angle) pair
    expected = by_hand(experiment, EPISODES, cartesian=True)
    scored = score_experiment(tmp_path, task=TASK, episodes=EPISODES)
    assert {key: scored[key] for key in expected} == expected
    assert scored["changes_from_published"]["task.cartesian_features"] is True


def test_run_trains_and_scores_a_benchmarl_cell(tmp_path, capsys):
    """`run --algos benchmarl/mappo` at a tiny budget: BenchMARL trains in its own process, the
    checkpoint is scored in another, and the cell is that checkpoint's scored figures."""
    tool, board, runs = load_tool(), tmp_path / "leaderboard.json", tmp_path / "runs"
    published = runs / "benchmarl" / "mappo" / TASK / "s0"  # a run of the published config
    published.mkdir(parents=True)
    (published / "eval.json").write_text("{}")
    argv = ["run", "--algos", "benchmarl/mappo", "--tasks", TASK, "--seeds", "0"]
    argv += ["--frames", "240", "--eval-episodes", "4", "--out", str(runs), "--json", str(board)]
    argv += [item for change in SMALL_ON_POLICY for item in ("--benchmarl-set", change)]
    assert tool.main(argv) == 0
    assert f"{TASK} benchmarl/mappo seed 0:" in capsys.readouterr().out
    cell = json.loads(board.read_text())[TASK]["benchmarl/mappo"]
    (folder,) = [path for path in published.parent.iterdir() if path != published]
    assert folder.name.startswith("s0-")  # the changed run beside the published one, not on it
    assert [path.name for path in published.iterdir()] == ["eval.json"]
    scored = score_experiment(folder, task=TASK, episodes=4)  # here, beside the tool's process
    assert cell["per_seed"] == {key: [scored[key]] for key in FIGURES}
    assert cell["source"] == "benchmarl" and cell["frames"] == scored["frames"] == 240
    assert cell["train_wall_s_mean"] == scored["train_wall_s"] > 0
    (command,) = cell["config"]["train_commands"]
    assert "algorithm=mappo task=mh_mujoco/spread_low_nearest seed=0" in command
    assert "experiment.max_n_frames=240" in command and SMALL_ON_POLICY[0] in command
    assert cell["config"]["changes_from_published"]["experiment.on_policy_minibatch_size"] == 60
    assert cell["config"]["checkpoints"] == [scored["checkpoint"]]

    before = board.read_bytes()
    assert exit_code(tool.main, argv) == 2  # the cell is there
    assert f"{TASK} / benchmarl/mappo" in one_error_line(capsys) and board.read_bytes() == before
    assert tool.main([*argv, "--replace"]) == 0  # done already: nothing trains again
    assert "seed 0:" not in capsys.readouterr().out
    assert json.loads(board.read_text())[TASK]["benchmarl/mappo"]["per_seed"] == cell["per_seed"]


def rewrite_config(folder: Path, **changes) -> None:
    """The experiment folder's config.pkl with some of its pickled items replaced."""
    path = next(folder.glob("*/config.pkl"))
    with path.open("rb") as f:
        items = [pickle.load(f) for _ in range(8)]
    names = ["task", "task_config", "algorithm", "model", "seed", "experiment", "critic", "calls"]
    for name, value in changes.items():
        items[names.index(name)] = value
    with path.open("wb") as f:
        for item in items:
            pickle.dump(item, f)


def test_an_experiment_without_the_global_state_is_a_change_from_published(trained, tmp_path):
    """`task.global_state=false` changes what BenchMARL's centralised critics see: scored, the
    experiment says so, and its cell is shown, not aggregated."""
    _, folder = trained
    stateless = tmp_path / "stateless"
    shutil.copytree(folder, stateless)
    task = MhMujocoTask[TASK.upper()].get_task()
    rewrite_config(stateless, task_config={**task.config, "global_state": False})
    scored = score_experiment(stateless, episodes=EPISODES)
    assert scored["changes_from_published"]["task.global_state"] is False
    assert (
        "task.global_state"
        not in score_experiment(folder, episodes=EPISODES)["changes_from_published"]
    )


def test_bad_input_is_one_error_line_and_nothing_written(trained, tmp_path, capsys):
    _, folder = trained
    (tmp_path / "empty").mkdir()
    resized = tmp_path / "resized"
    shutil.copytree(folder, resized)
    task = MhMujocoTask[TASK.upper()].get_task()
    rewrite_config(resized, task_config={**task.config, "num_robots": 2})
    other = tmp_path / "other"
    shutil.copytree(folder, other)
    matched = MhMujocoTask.SPREAD_LOW_MATCHED.get_task()
    rewrite_config(other, task=matched, task_config=matched.config)
    cases = [
        ([str(tmp_path / "nowhere")], "no such file or folder"),
        ([str(tmp_path / "empty")], "no BenchMARL checkpoint there"),
        ([str(resized)], "task options that change it: num_robots=2 (the suite's 3)"),
        ([str(other)], "trained mh_mujoco/spread_low_matched; scored are the suite's tasks"),
        ([str(folder), "--task", "spread_mid"], "not mh_mujoco/spread_mid"),
        ([str(folder), "--task", "spread_low_assigned"], "is not a suite task"),
    ]
    for argv, says in cases:
        assert exit_code(score_main, argv) == 2
        assert says in one_error_line(capsys)

    tool, board = load_tool(), tmp_path / "leaderboard.json"
    for argv, says in (
        (["score", "--benchmarl", str(tmp_path / "empty")], "no BenchMARL checkpoint"),
        (["score", "--benchmarl", str(folder), "--tasks", "spread_mid"], "not mh_mujoco/spread"),
        (["score", "--benchmarl", str(folder), "--benchmarl", str(folder)], "repeat a training"),
        (["score", "--benchmarl", str(folder), "--name", "x"], "drop --name"),
        (["run", "--algos", "benchmarl/iddpg", "--ray"], "not on Ray"),
        (["run", "--algos", "benchmarl/iddpg", "--benchmarl-set", "seed=1"], "sets seed itself"),
        (["run", "--algos", "benchmarl/iddpg", "--benchmarl-set", "lr"], "KEY=VALUE"),
    ):
        assert exit_code(tool.main, [*argv, "--json", str(board)]) == 2
        assert says in one_error_line(capsys)
    assert not board.exists()

    # the command itself: one line, no traceback
    command = [sys.executable, "-m", "mh_mujoco.benchmarl.score", str(tmp_path / "empty")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith("error: ")
    assert result.stdout == ""
