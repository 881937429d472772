"""The BenchMARL task family: registration, the documented command, both backends, discrete
actions. CI-sized runs (a few hundred env steps each)."""

import csv
import subprocess
import sys

from conftest import require_extra

require_extra(
    "benchmarl", "make setup (the torchrl extra, then BenchMARL without its dependencies)"
)
from benchmarl.algorithms import IqlConfig, MappoConfig  # noqa: E402
from benchmarl.environments import task_config_registry  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

from mh_mujoco.benchmarl import MhMujocoTask, register  # noqa: E402
from mh_mujoco.task import task_names  # noqa: E402

SMALL = [  # 2 iterations of 120 frames (40-step episodes in 3 envs), no evaluation
    "experiment.max_n_frames=240",
    "experiment.on_policy_collected_frames_per_batch=120",
    "experiment.on_policy_n_envs_per_worker=3",
    "experiment.on_policy_n_minibatch_iters=1",
    "experiment.on_policy_minibatch_size=60",
    "experiment.evaluation=false",
]


def small_config(tmp_path) -> ExperimentConfig:
    config = ExperimentConfig.get_from_yaml()
    config.loggers, config.create_json, config.evaluation = [], False, False
    config.max_n_frames, config.save_folder = 240, str(tmp_path)
    for kind in ("on_policy", "off_policy"):
        setattr(config, f"{kind}_collected_frames_per_batch", 120)
        setattr(config, f"{kind}_n_envs_per_worker", 3)
    config.on_policy_n_minibatch_iters, config.on_policy_minibatch_size = 1, 60
    config.off_policy_n_optimizer_steps, config.off_policy_train_batch_size = 4, 32
    return config


def run(task, algorithm, tmp_path) -> Experiment:
    mlp = MlpConfig.get_from_yaml()
    experiment = Experiment(
        task=task,
        algorithm_config=algorithm,
        model_config=mlp,
        critic_model_config=mlp,
        seed=0,
        config=small_config(tmp_path),
    )
    experiment.run()
    return experiment


def test_every_task_is_registered():
    register()
    for name in task_names():
        task = task_config_registry[f"mh_mujoco/{name}"]
        assert task is MhMujocoTask[name.upper()]
        assert task.get_task().config == {"backend": "batched", "max_steps": None, "nthread": 0}


def test_the_documented_command_trains_mappo_on_the_batched_env(tmp_path):
    command = [sys.executable, "-m", "mh_mujoco.benchmarl", "algorithm=mappo"]
    command += ["task=mh_mujoco/spread_low", *SMALL, f"hydra.run.dir={tmp_path}"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    frames = next(tmp_path.rglob("counters_total_frames.csv"))
    assert [int(float(row[1])) for row in csv.reader(frames.open())] == [120, 240]
    success = next(tmp_path.rglob("collection_episode_end_success.csv"))
    values = [float(row[1]) for row in csv.reader(success.open())]
    assert len(values) == 2 and all(0.0 <= v <= 1.0 for v in values)


def test_the_pettingzoo_backend_runs_the_same_task(tmp_path):
    task = MhMujocoTask.SPREAD_LOW.get_task()
    task.config["backend"] = "pettingzoo"
    experiment = run(task, MappoConfig.get_from_yaml(), tmp_path)
    assert experiment.total_frames == 240
    assert experiment.test_env.batch_size == ()  # one env; BenchMARL serialises the copies


def test_a_discrete_action_algorithm(tmp_path):
    experiment = run(MhMujocoTask.SPREAD_MID.get_task(), IqlConfig.get_from_yaml(), tmp_path)
    assert experiment.total_frames == 240
    assert not experiment.continuous_actions
