"""The BenchMARL task family: registration, its options and shipped YAMLs, the documented
command (with success and coverage in the evaluation logs, and videos), both backends (each
handing out the project's own rewards), discrete actions. CI-sized runs (a few hundred env
steps each)."""

import csv
import json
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
from mh_mujoco.benchmarl import (  # noqa: E402
    BACKENDS,
    EvaluationFigures,
    MhMujocoTask,
    MhMujocoTaskConfig,
    episode_figures,
    register,
)
from mh_mujoco.benchmarl.configs import yaml_text  # noqa: E402
from mh_mujoco.benchmarl.evaluation import (  # noqa: E402
    collection_figures,
    evaluation_ends,
    torchvision_loads,
)
from mh_mujoco.benchmarl.run import SEARCH_PATH, check_overrides, hydra_arguments  # noqa: E402
from mh_mujoco.benchmarl.task import CONF_DIR, task_spec  # noqa: E402
from mh_mujoco.errors import UserError  # noqa: E402
from mh_mujoco.suite import suite_names  # noqa: E402
from mh_mujoco.task import load_task, task_names  # noqa: E402

SMALL = [  # 2 iterations of 120 frames (40-step episodes in 3 envs), no evaluation
    "experiment.max_n_frames=240",
    "experiment.on_policy_collected_frames_per_batch=120",
    "experiment.on_policy_n_envs_per_worker=3",
    "experiment.on_policy_n_minibatch_iters=1",
    "experiment.on_policy_minibatch_size=60",
    "experiment.evaluation_interval=120",  # an evaluation of 2 episodes after each iteration
    "experiment.evaluation_episodes=2",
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


def run(task, algorithm, tmp_path, callbacks=(), config=None) -> Experiment:
    mlp = MlpConfig.get_from_yaml()
    experiment = Experiment(
        callbacks=list(callbacks),
        task=task,
        algorithm_config=algorithm,
        model_config=mlp,
        critic_model_config=mlp,
        seed=0,
        config=small_config(tmp_path) if config is None else config,
    )
    experiment.run()
    return experiment


def test_every_task_is_registered_with_its_own_spec():
    """Every task resolves; its default options (a suite task's: its shipped YAML's) give
    the task itself, run flat."""
    register()
    fields = set(MhMujocoTaskConfig.__dataclass_fields__)
    for name in task_names():
        task = task_config_registry[f"mh_mujoco/{name}"]
        assert task is MhMujocoTask[name.upper()]
        config = task.get_task().config
        assert set(config) == fields and config["backend"] == "batched"
        assert task.get_task().spec() == load_task(name).flat()
    assert MhMujocoTask.SPREAD_LOW.get_task().config["max_steps"] == 40  # from its YAML
    assert MhMujocoTask.SPREAD_LOW_MATCHED.get_task().config["max_steps"] is None  # no YAML


def test_the_suite_ships_its_yamls_generated_from_the_tasks():
    shipped = sorted(path.stem for path in (CONF_DIR / "task" / "mh_mujoco").glob("*.yaml"))
    assert shipped == sorted(suite_names()), "python -m mh_mujoco.benchmarl.configs"
    for name in shipped:
        text = (CONF_DIR / "task" / "mh_mujoco" / f"{name}.yaml").read_text()
        assert text == yaml_text(name), f"{name}.yaml: python -m mh_mujoco.benchmarl.configs"
    text = yaml_text("spread_high_nearest_path")
    assert "num_robots: 3\n" in text and "arena: high " in text and "max_steps: 40 " in text


def test_the_task_options_override_the_task():
    options = {
        "num_robots": 4,
        "arena": "mid",
        "options": {"reward": {"target_bonus": 2.0}, "success_radius": 0.2, "robot": "diff_drive"},
    }
    spec = task_spec("spread_low_nearest", options)
    base = load_task("spread_low_nearest")
    assert (spec.num_robots, spec.num_goals, spec.arena) == (4, 4, "mid")  # M follows N
    assert (spec.reward.target_bonus, spec.success_radius, spec.robot) == (2.0, 0.2, "diff_drive")
    assert spec.reward.goal_term == base.reward.goal_term and spec.goal_order == base.goal_order
    assert task_spec("spread_low", {"num_robots": 4, "num_goals": 2}).num_goals == 2
    task = MhMujocoTask.SPREAD_LOW_NEAREST.get_task(
        {**MhMujocoTask.SPREAD_LOW_NEAREST.get_task().config, "num_robots": 2, "max_steps": 7}
    )
    env = task.get_env_fun(num_envs=3, continuous_actions=True, seed=0, device="cpu")()
    assert env.group_map["agents"] == ["robot_0", "robot_1"] and task.max_steps(env) == 7
    rollout = env.rollout(20)
    assert rollout.shape == (3, 7) and rollout.device == torch.device("cpu")
    assert rollout["next", "state"].shape[-1] == 4 * 2 + 2 * 2
    bad = [
        ({"num_robot": 3}, "unknown mh_mujoco task option.*num_robot; valid: backend"),
        ({"options": {"goal_ordr": "x"}}, "unknown TaskSpec field.*goal_ordr; valid: .*goal_order"),
        ({"options": {"goal_order": "x"}}, "unknown goal_order 'x'; valid: fixed"),
        ({"options": {"reward": {"bonus": 1}}}, "unknown RewardSpec field.*bonus; valid: .*credit"),
        ({"backend": "gpu"}, "unknown task.backend 'gpu'; valid: batched, pettingzoo"),
        ({"num_robots": 0}, "num_robots must be an integer >= 1"),
        ({"arena": "nowhere"}, "nowhere"),
        ({"cartesian_features": "yes"}, "task.cartesian_features must be true or false"),
        (
            {"cartesian_features": True, "backend": "pettingzoo"},
            "task.cartesian_features needs task.backend=batched",
        ),
    ]
    for config, message in bad:
        with pytest.raises(ValueError, match=message):
            MhMujocoTask.SPREAD_LOW.get_task(config).get_env_fun(2, True, 0, "cpu")()


def test_the_cartesian_features_option_widens_what_the_algorithms_see():
    """`task.cartesian_features=true` (hydra's override on a shipped YAML, or the config's
    field): the observation BenchMARL's networks get has one (dx, dy) per (distance, angle)
    pair appended, the `nets.cartesian_features` of the env's own observation; false, the
    shipped default, leaves it as it was."""
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from mh_mujoco.learn.nets import cartesian_features

    register()
    overrides = ["algorithm=mappo", "task=mh_mujoco/spread_low_nearest"]
    overrides += [f"hydra.searchpath=[{SEARCH_PATH}]", "task.cartesian_features=true"]
    with initialize_config_module("benchmarl.conf", version_base=None):
        composed = compose("config", overrides=overrides)
    config = OmegaConf.to_container(composed.task, resolve=True)  # as BenchMARL reads it
    assert config["cartesian_features"] is True and config["max_steps"] == 40
    shipped = MhMujocoTask.SPREAD_LOW_NEAREST.get_task()
    assert shipped.config["cartesian_features"] is False
    tasks = (shipped, MhMujocoTask.SPREAD_LOW_NEAREST.get_task(config))
    envs = [
        task.get_env_fun(num_envs=2, continuous_actions=True, seed=3, device="cpu")()
        for task in tasks
    ]
    d = envs[0].env.obs_dim(0)
    widths = [
        task.observation_spec(env)["agents", "observation"].shape[-1]
        for task, env in zip(tasks, envs, strict=True)
    ]
    assert widths == [d, d + (d - 4)]
    polar, wide = (env.reset()["agents", "observation"] for env in envs)
    assert torch.equal(wide, cartesian_features(polar))


def test_without_the_global_state_a_centralised_critic_sees_every_observation(tmp_path):
    """The shipped default hands BenchMARL the global state, which MADDPG's critic then takes
    (with every action); `task.global_state=false` gives no state, and the critic takes every
    agent's observation and action instead, as on VMAS's tasks."""
    from benchmarl.algorithms import MaddpgConfig

    register()
    shipped = MhMujocoTask.SPREAD_LOW_NEAREST.get_task()
    assert shipped.config["global_state"] is True
    stateless = MhMujocoTask.SPREAD_LOW_NEAREST.get_task({**shipped.config, "global_state": False})
    critic_inputs = []
    for task in (shipped, stateless):
        folder = tmp_path / str(len(critic_inputs))
        folder.mkdir()
        experiment = run(task, MaddpgConfig.get_from_yaml(), folder)
        critic_inputs.append(set(experiment.losses["agents"].value_network.in_keys))
    assert critic_inputs[0] == {"state", ("agents", "action")}
    assert critic_inputs[1] == {("agents", "observation"), ("agents", "action")}
    env = stateless.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    assert stateless.state_spec(env) is None and shipped.state_spec(env) is not None
    with pytest.raises(ValueError, match="task.global_state must be true or false"):
        MhMujocoTask.SPREAD_LOW.get_task({"global_state": "no"}).get_env_fun(2, True, 0, "cpu")()


def test_episode_figures_at_the_reported_radii():
    """The per-episode figures of an evaluation: each episode's first done step, success
    at 0.1/0.2/0.3 m read off its worst-goal distance."""
    from tensordict import TensorDict

    worst = torch.tensor([0.05, 0.15, 0.25, 0.35])
    rollouts = []
    for i, distance in enumerate(worst):  # episode i: done at step 1, a later step differs
        done = torch.tensor([[False], [True], [False]])
        figures = {
            "worst_goal_distance": torch.tensor([[9.0], [distance], [0.0]]),
            "success": torch.tensor([[0.0], [float(i == 0)], [1.0]]),
            "coverage": torch.tensor([[0.0], [0.5], [1.0]]),
        }
        nxt = TensorDict({"done": done, **figures}, batch_size=(3,))
        rollouts.append(TensorDict({"next": nxt}, batch_size=(3,)))
    figures = episode_figures(evaluation_ends(rollouts))
    assert figures["success"].tolist() == [1.0, 0.0, 0.0, 0.0]
    assert figures["coverage"].tolist() == [0.5] * 4
    assert figures["success_rate_at_0.1m"].tolist() == [1.0, 0.0, 0.0, 0.0]
    assert figures["success_rate_at_0.2m"].tolist() == [1.0, 1.0, 0.0, 0.0]
    assert figures["success_rate_at_0.3m"].tolist() == [1.0, 1.0, 1.0, 0.0]
    batch = torch.stack(rollouts)  # (4, 3), as a collected batch: the 4 done steps count
    logged = collection_figures(batch)
    assert logged["collection/episode_end/success_rate_at_0.2m"] == 0.5
    assert logged["collection/episode_end/coverage"] == 0.5


def test_the_command_puts_the_yamls_on_hydras_search_path():
    assert hydra_arguments(["task=mh_mujoco/spread_low"]) == [
        f"hydra.searchpath=[{SEARCH_PATH}]",
        "experiment.loggers=[csv]",
        "task=mh_mujoco/spread_low",
    ]
    mine = hydra_arguments(["hydra.searchpath=[file:///tmp/conf]", "experiment.loggers=[]"])
    assert mine == [f"hydra.searchpath=[file:///tmp/conf,{SEARCH_PATH}]", "experiment.loggers=[]"]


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


def scalars(run, name: str) -> list[float]:
    return [float(row[1]) for row in csv.reader(next(run.rglob(f"{name}.csv")).open())]


def test_the_documented_command_trains_mappo_on_the_batched_env(tmp_path):
    """The command with a suite task's YAML and a robot count of 2: BenchMARL's csv logs
    hold success (at three radii), coverage and worst-goal distance of its evaluations and
    collections, its marl-eval JSON the per-episode figures, and its evaluation videos are
    the env's own frames."""
    command = [sys.executable, "-m", "mh_mujoco.benchmarl", "algorithm=mappo"]
    command += ["task=mh_mujoco/spread_low_nearest", "task.num_robots=2", *SMALL]
    command += [f"hydra.run.dir={tmp_path}"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    config = (tmp_path / ".hydra" / "config.yaml").read_text()  # the YAML, then the override
    assert "max_steps: 40" in config and "num_robots: 2" in config and "arena: low" in config
    assert scalars(tmp_path, "counters_total_frames") == [120, 240]
    for name in ("collection_episode_end_success", "eval_success", "eval_coverage"):
        values = scalars(tmp_path, name)
        assert len(values) == 2 and all(0.0 <= v <= 1.0 for v in values), name
    radii = [scalars(tmp_path, f"eval_success_rate_at_{r}m") for r in ("0.1", "0.2", "0.3")]
    assert radii[0] == scalars(tmp_path, "eval_success")  # the task's radius is 0.1 m
    assert all(a <= b <= c for a, b, c in zip(*radii, strict=True))
    assert all(0.0 < d < 6.0 for d in scalars(tmp_path, "eval_worst_goal_distance"))
    # the logged rewards are the env's: negative (distances to goals), never all zero
    assert all(r < -1.0 for r in scalars(tmp_path, "collection_agents_reward_episode_reward_mean"))
    (report,) = list(tmp_path.rglob("mappo_*.json"))
    seeds = json.loads(report.read_text())["mh_mujoco"]["spread_low_nearest"]["mappo"]
    step = seeds["seed_0"]["step_2"]
    assert len(step["success"]) == len(step["coverage"]) == len(step["return"]) == 2
    videos = sorted(tmp_path.rglob("videos/eval_video_*.mp4"))
    assert len(videos) == 2, "one video per evaluation"
    if not torchvision_loads():  # written through imageio
        import imageio.v3 as iio

        frames = iio.imread(videos[-1])
        assert frames.shape[0] == 39 and frames.shape[-1] == 3  # BenchMARL drops the last
        assert frames.std() > 0 and np.abs(frames[0].astype(int) - frames[-1]).max() > 0


def test_the_command_refuses_a_bad_task_option_in_one_line(tmp_path):
    command = [sys.executable, "-m", "mh_mujoco.benchmarl", "algorithm=mappo"]
    command += ["task=mh_mujoco/spread_low", "+task.options.goal_order=sideways"]
    command += [f"hydra.run.dir={tmp_path}"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[-1] == (
        "error: mh_mujoco/spread_low: unknown goal_order 'sideways'; valid: fixed, matched, nearest"
    )


@pytest.mark.parametrize(
    "args, line",
    [
        (
            ["algorithm=nope", "task=mh_mujoco/spread_low"],
            "Could not find 'algorithm/nope'; valid: iddpg, ippo, iql, isac, maddpg, mappo, "
            "masac, qmix, vdn",
        ),
        (["algorithm=mappo", "task=mh_mujoco/nope"], "valid: mh_mujoco/spread_high, "),
        (
            ["algorithm=mappo", "task=mh_mujoco/spread_low", "experiment.nope=3"],
            "Could not override 'experiment.nope'. (Key 'nope' not in 'ExperimentConfig')",
        ),
        (
            ["algorithm=mappo", "task=mh_mujoco/spread_low", "experiment.max_n_frames=abc"],
            "experiment.max_n_frames=abc (Value 'abc' of type 'str' could not be converted",
        ),
    ],
)
def test_hydras_own_refusals_are_one_line(args, line):
    with pytest.raises(UserError) as caught:
        check_overrides(hydra_arguments(args))
    assert line in str(caught.value) and "\n" not in str(caught.value)
    check_overrides(hydra_arguments(["algorithm=mappo", "task=mh_mujoco/spread_low"]))


def test_the_command_refuses_an_unknown_algorithm_with_exit_2(tmp_path):
    command = [sys.executable, "-m", "mh_mujoco.benchmarl", "algorithm=mapo"]
    command += ["task=mh_mujoco/spread_low", f"hydra.run.dir={tmp_path}"]
    result = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2, result.stderr[-2000:]
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "'algorithm/mapo'; valid: " in last
    assert "HYDRA_FULL_ERROR" not in result.stderr and not (tmp_path / ".hydra").exists()


def test_the_pettingzoo_backend_runs_the_same_task_with_evaluation_figures(tmp_path):
    """From Python, with the callback: the evaluation figures come through the PettingZoo
    adapter's infos (one env; BenchMARL serialises the copies)."""
    task = MhMujocoTask.SPREAD_LOW.get_task()
    task.config["backend"] = "pettingzoo"
    config = small_config(tmp_path)
    config.loggers, config.evaluation = ["csv"], True
    config.evaluation_interval, config.evaluation_episodes = 120, 2
    experiment = run(task, MappoConfig.get_from_yaml(), tmp_path, [EvaluationFigures()], config)
    assert experiment.total_frames == 240
    assert experiment.test_env.batch_size == ()
    assert not task.has_render(experiment.test_env)
    for name in ("eval_success", "eval_coverage", "eval_success_rate_at_0.3m"):
        values = scalars(tmp_path, name)
        assert len(values) == 2 and all(0.0 <= v <= 1.0 for v in values), name


def test_a_discrete_action_algorithm(tmp_path):
    experiment = run(MhMujocoTask.SPREAD_MID.get_task(), IqlConfig.get_from_yaml(), tmp_path)
    assert experiment.total_frames == 240
    assert not experiment.continuous_actions
