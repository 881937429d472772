"""The BenchMARL task family: registration, the documented command, both backends (each handing
out the project's own rewards), discrete actions. CI-sized runs (a few hundred env steps each)."""

import csv
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import require_extra

require_extra(
    "benchmarl", "make setup (the torchrl extra, then BenchMARL without its dependencies)"
)
from benchmarl.algorithms import IqlConfig, MappoConfig  # noqa: E402
from benchmarl.environments import task_config_registry  # noqa: E402
from benchmarl.experiment import Experiment, ExperimentConfig  # noqa: E402
from benchmarl.models.mlp import MlpConfig  # noqa: E402

import mh_mujoco  # noqa: E402
from mh_mujoco.benchmarl import BACKENDS, MhMujocoTask, register  # noqa: E402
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_rewards_benchmarl_gets_are_the_envs_own(backend):
    """The env BenchMARL builds for a task (either backend) pays every agent, at every step,
    the reward that the project's own env (batched, or PettingZoo) pays for the same random
    actions from the same seed; per-robot credit, so the agents' rewards differ."""
    task = MhMujocoTask.SPREAD_LOW_MATCHED.get_task()
    task.config["backend"] = backend
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=4, device="cpu")()
    shape = env.full_action_spec["agents", "action"].shape  # (2, N, 5) batched, (N, 5) one env
    generator, actions = torch.Generator().manual_seed(0), []

    def act(td):
        actions.append(torch.rand(shape, generator=generator))
        return td.set(("agents", "action"), actions[-1])

    rollout = env.rollout(100, policy=act)  # one episode: it stops at the time limit
    rewards = rollout["next", "agents", "reward"][..., 0].numpy()  # ([2,] T, N)
    if backend == "batched":
        reference = mh_mujoco.make_env("spread_low_matched", num_envs=2, seed=4, flat=True)
        reference.reset()
        expected = np.stack([reference.step(a.numpy()).reward for a in actions], axis=1)
    else:  # TorchRL's PettingZooWrapper resets with its seed once, then the rollout resets
        zoo = mh_mujoco.parallel_env("spread_low_matched", seed=4)
        zoo.reset(seed=4)
        zoo.reset()
        expected = []
        for action in actions:
            _, reward, *_ = zoo.step(dict(zip(zoo.possible_agents, action.numpy(), strict=True)))
            expected.append([reward[agent] for agent in zoo.possible_agents])
    assert rewards.shape[-2] == len(actions) == task.max_steps(env)
    np.testing.assert_allclose(rewards, np.asarray(expected), rtol=1e-6, atol=1e-6)
    assert np.ptp(rewards, axis=-1).max() > 0.1 and np.abs(rewards).min() > 0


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
    # the logged rewards are the env's: negative (distances to goals), never all zero
    rewards = next(tmp_path.rglob("collection_agents_reward_episode_reward_mean.csv"))
    assert all(float(row[1]) < -1.0 for row in csv.reader(rewards.open()))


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
