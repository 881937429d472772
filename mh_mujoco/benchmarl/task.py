"""The BenchMARL task family `mh_mujoco/<task>`: its options, its TaskClass and its registry."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any, Optional

from benchmarl.environments import Task, TaskClass, task_config_registry
from hydra.core.config_store import ConfigStore
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase

from mh_mujoco.adapters import flat_task
from mh_mujoco.benchmarl.evaluation import collection_figures, render_frame
from mh_mujoco.errors import UserError
from mh_mujoco.task import RangeSensing, RewardSpec, TaskError, TaskSpec, load_task, task_names

ENV_NAME = "mh_mujoco"
BACKENDS = ("batched", "pettingzoo")
SCHEMA = f"{ENV_NAME}_config"
"""The options' schema in hydra's ConfigStore (group `task`), which the task YAMLs extend."""
NESTED = {"reward": RewardSpec, "sensing": RangeSensing}
"""The TaskSpec fields that `options` takes as a dict of their own fields."""
CONF_DIR = Path(__file__).resolve().parent / "conf"
"""The family's hydra configs: `task/mh_mujoco/<task>.yaml` (`mh_mujoco.benchmarl.configs`)."""


@dataclasses.dataclass
class MhMujocoTaskConfig:
    """The options of an mh_mujoco BenchMARL task (hydra's `task.<field>=...`). None keeps
    the task's own value (`tasks/`); the task's fields are defined (and checked) by TaskSpec."""

    backend: str = "batched"
    """"batched": one batched TorchRL env of B environments; "pettingzoo": B single-env
    PettingZoo adapters in a SerialEnv (the path a PettingZoo user gets, for comparison)."""
    max_steps: Optional[int] = None  # noqa: UP045 - hydra's structured configs need Optional
    """Episode length in real steps (None: the task's T)."""
    nthread: int = 0
    """Threads for MuJoCo's batch (0: all CPUs); the batched backend only."""
    num_robots: Optional[int] = None  # noqa: UP045
    """N, robots (agents) per environment (TaskSpec.num_robots)."""
    num_goals: Optional[int] = None  # noqa: UP045
    """M, goals per environment (None: the task's M, or N when num_robots is set on a task
    with as many goals as robots, as the spread tasks have)."""
    arena: Optional[str] = None  # noqa: UP045
    """An arena name in assets/arenas/ or an MJCF .xml path (TaskSpec.arena)."""
    options: dict[str, Any] = dataclasses.field(default_factory=dict)
    """Any other TaskSpec field by name, e.g. {goal_order: nearest, success_radius: 0.2,
    robot: diff_drive}; `reward` and `sensing` take a dict of their own fields."""
    cartesian_features: bool = False
    """Append `(d cos a, d sin a)` of every (distance, angle) pair to the observation, as the
    project's learners do for their networks (`cartesian_inputs`); the batched backend only."""
    global_state: bool = True
    """Give BenchMARL the global `state` (every robot's [x, y, vx, vy], every goal's [x, y]),
    which centralised critics (MADDPG's, MASAC's, MAPPO's) then take as their input. False: no
    state, and they take every agent's observation instead, as on VMAS's tasks, which have none
    (docs/LEADERBOARD.md, "Why BenchMARL's MADDPG fails")."""


def option_names() -> list[str]:
    return [field.name for field in dataclasses.fields(MhMujocoTaskConfig)]


def task_options(config: dict[str, Any]) -> MhMujocoTaskConfig:
    """`config` (a BenchMARL task config) as MhMujocoTaskConfig; UserError (a ValueError)
    naming what is unknown or invalid and what is valid."""
    unknown = sorted(set(config) - set(option_names()))
    if unknown:
        raise UserError(
            f"unknown mh_mujoco task option(s) {', '.join(unknown)}; valid: {', '.join(option_names())}"
        )
    options = MhMujocoTaskConfig(**config)
    if options.backend not in BACKENDS:
        raise UserError(f"unknown task.backend {options.backend!r}; valid: {', '.join(BACKENDS)}")
    if not isinstance(options.options, dict):
        raise UserError(
            f"task.options must be a mapping of TaskSpec fields, got {options.options!r}"
        )
    if not isinstance(options.cartesian_features, bool):
        raise UserError(
            f"task.cartesian_features must be true or false, got {options.cartesian_features!r}"
        )
    if not isinstance(options.global_state, bool):
        raise UserError(f"task.global_state must be true or false, got {options.global_state!r}")
    if options.cartesian_features and options.backend != "batched":
        raise UserError(
            "task.cartesian_features needs task.backend=batched (the PettingZoo adapter gives "
            "the env's observation as is)"
        )
    return options


def task_spec(name: str, config: dict[str, Any]) -> TaskSpec:
    """Task `name` of `tasks/` with the overrides of `config` (MhMujocoTaskConfig's fields),
    as full (not yet flat) TaskSpec.

    Raises:
        UserError: an unknown option, or an option TaskSpec refuses (its message says why).
    """
    options = task_options(config)
    base = load_task(name)
    data = base.to_dict()
    spec_fields = {field.name for field in dataclasses.fields(TaskSpec)} - {"name"}
    unknown = sorted(set(options.options) - spec_fields)
    if unknown:
        raise UserError(
            f"unknown TaskSpec field(s) in task.options: {', '.join(unknown)}; valid: "
            f"{', '.join(sorted(spec_fields))}"
        )
    for key, value in options.options.items():
        if key in NESTED and isinstance(value, dict):
            valid = {field.name for field in dataclasses.fields(NESTED[key])}
            if set(value) - valid:
                raise UserError(
                    f"unknown {NESTED[key].__name__} field(s) in task.options.{key}: "
                    f"{', '.join(sorted(set(value) - valid))}; valid: {', '.join(sorted(valid))}"
                )
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    if options.num_robots is not None:
        data["num_robots"] = options.num_robots
        if options.num_goals is None and base.num_goals == base.num_robots:
            data["num_goals"] = options.num_robots
    if options.num_goals is not None:
        data["num_goals"] = options.num_goals
    if options.arena is not None:
        data["arena"] = _arena(options.arena)
    try:
        return TaskSpec.from_dict(data)
    except TaskError as error:
        raise UserError(f"mh_mujoco/{name}: {error}") from None


def _arena(arena: str) -> str:
    """An arena name, or an .xml path made absolute from where the command was started
    (hydra may have changed the working directory to the run's)."""
    if not arena.endswith(".xml") or Path(arena).is_absolute():
        return arena
    from hydra.utils import to_absolute_path

    return to_absolute_path(arena)


class MhMujocoClass(TaskClass):
    """BenchMARL's TaskClass of one mh_mujoco task (its name is the task's, upper case)."""

    @property
    def task_name(self) -> str:
        return self.name.lower()

    @property
    def options(self) -> MhMujocoTaskConfig:
        return task_options(self.config)

    def spec(self) -> TaskSpec:
        """The task with this config's overrides, flat, of `max_steps` real steps: what the
        env runs."""
        return flat_task(task_spec(self.task_name, self.config), self.options.max_steps)

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device
    ) -> Callable[[], EnvBase]:
        options, spec = self.options, self.spec()
        if options.backend == "batched":
            from mh_mujoco.torchrl import RealLevelTorchEnv

            return lambda: RealLevelTorchEnv(
                spec,
                num_envs=num_envs,
                seed=seed,
                continuous_actions=continuous_actions,
                device=device,
                nthread=options.nthread,
                cartesian_features=options.cartesian_features,
            )
        if not continuous_actions:
            raise UserError(
                "the pettingzoo backend has continuous actions only; use task.backend=batched "
                "for algorithms with discrete actions"
            )
        from torchrl.envs.libs.pettingzoo import PettingZooWrapper

        from mh_mujoco.pettingzoo import parallel_env

        def make() -> EnvBase:
            env = parallel_env(spec, seed=seed)
            return PettingZooWrapper(
                env,
                group_map={"agents": list(env.possible_agents)},
                return_state=options.global_state,
                use_mask=False,
                device=device,
                seed=seed,
            )

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return self.options.backend == "batched"

    def max_steps(self, env: EnvBase) -> int:
        return self.spec().episode_steps

    def has_render(self, env: EnvBase) -> bool:
        """The batched env renders its first environment offscreen (`RealLevelTorchEnv.render`)
        for BenchMARL's evaluation videos; `render_callback` gives csv loggers an mp4 writer
        where torchvision, which torchrl's writes them with, is missing."""
        return self.options.backend == "batched"

    @staticmethod
    def render_callback(experiment, env: EnvBase, data: TensorDictBase):
        return render_frame(experiment, env)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched
        return Composite(
            {
                group: Composite(
                    {"observation": spec[group, "observation"].clone()}, shape=spec[group].shape
                )
                for group in self.group_map(env)
            }
        )

    def info_spec(self, env: EnvBase) -> Composite | None:
        return None

    def state_spec(self, env: EnvBase) -> Composite | None:
        if not self.options.global_state:
            return None
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return ENV_NAME

    @staticmethod
    def log_info(batch: TensorDictBase) -> dict[str, float]:
        """Success (at the task's radius and at REPORT_RADII), coverage and worst-goal
        distance over the episodes that ended in the collected `batch`."""
        return collection_figures(batch)


def task_yaml(name: str) -> Path:
    """Where task `name`'s BenchMARL YAML is shipped (it may not exist)."""
    return CONF_DIR / "task" / ENV_NAME / f"{name}.yaml"


class _MhMujocoTaskBase(Task):
    """The Enum of the family's tasks; configs from the shipped YAMLs, else the defaults."""

    @staticmethod
    def associated_class():
        return MhMujocoClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with the options of the YAML at `path` (None: the one shipped for this
        task in `conf/task/mh_mujoco/`, or MhMujocoTaskConfig's defaults where none is)."""
        from benchmarl.utils import _read_yaml_config

        config = dataclasses.asdict(MhMujocoTaskConfig())
        shipped = task_yaml(self.name.lower())
        if path is None and shipped.is_file():
            path = str(shipped)
        if path is not None:
            config.update(_read_yaml_config(path))
        task_options(config)  # unknown or invalid options: a clear error now
        return self.get_task(config=config)


MhMujocoTask = _MhMujocoTaskBase("MhMujocoTask", [name.upper() for name in task_names()])
"""One member per task in `tasks/` (SPREAD_LOW, SPREAD_MID, ...)."""


def register() -> None:
    """Add the family to BenchMARL's task registry and its configs to hydra's ConfigStore:
    the options' schema as `task/mh_mujoco_config` (which the shipped YAMLs extend) and,
    for the tasks with no YAML, their defaults as `task/mh_mujoco/<task>`, so that
    `task=mh_mujoco/<task>` resolves (with `conf/` on hydra's search path, as `run.main`
    puts it). Safe to call again."""
    store = ConfigStore.instance()
    store.store(group="task", name=SCHEMA, node=MhMujocoTaskConfig)
    for task in MhMujocoTask:
        name = task.name.lower()
        task_config_registry[f"{ENV_NAME}/{name}"] = task
        if not task_yaml(name).is_file():
            store.store(group=f"task/{ENV_NAME}", name=name, node=MhMujocoTaskConfig)
