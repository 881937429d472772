"""The mh_mujoco tasks as a BenchMARL task family, `mh_mujoco/<task>` (every task in `tasks/`).

From the command line (BenchMARL's hydra entry point, with this family registered first):

    python -m mh_mujoco.benchmarl algorithm=mappo task=mh_mujoco/spread_low \\
        experiment.max_n_frames=120000 experiment.on_policy_n_envs_per_worker=60

Any BenchMARL algorithm (mappo, ippo, maddpg, masac, iddpg, isac, qmix, vdn, iql) and any of
BenchMARL's overrides apply. The task's own options are `task.backend` ("batched": the batched
TorchRL env `mh_mujoco.torchrl_env`, B = the experiment's n_envs_per_worker in one call;
"pettingzoo": the single-env PettingZoo adapter through TorchRL's PettingZooWrapper, B copies in
a SerialEnv, to compare) and `task.max_steps` (episode length in real steps, null: the task's
T). Unless the command names `experiment.loggers`, only the csv logger is used (BenchMARL's
default also wants wandb).

From Python: `register()` adds the family to BenchMARL's registries, then
`MhMujocoTask.SPREAD_LOW.get_task()` is a TaskClass for `benchmarl.experiment.Experiment`.
Needs the `torchrl` extra.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
import warnings
from collections.abc import Callable
from typing import Optional

import torch
from benchmarl.environments import Task, TaskClass, task_config_registry
from hydra.core.config_store import ConfigStore
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase

from mh_mujoco.adapters import GOAL_FIGURES, flat_task
from mh_mujoco.task import task_names

ENV_NAME = "mh_mujoco"
BACKENDS = ("batched", "pettingzoo")


@dataclasses.dataclass
class MhMujocoTaskConfig:
    """The options of an mh_mujoco BenchMARL task (hydra's `task.<field>=...`)."""

    backend: str = "batched"
    """"batched": one batched TorchRL env of B environments; "pettingzoo": B single-env
    PettingZoo adapters in a SerialEnv (the path a PettingZoo user gets, for comparison)."""
    max_steps: Optional[int] = None  # noqa: UP045 - hydra's structured configs need Optional
    """Episode length in real steps (None: the task's T)."""
    nthread: int = 0
    """Threads for MuJoCo's batch (0: all CPUs); the batched backend only."""


class MhMujocoClass(TaskClass):
    """BenchMARL's TaskClass of one mh_mujoco task (its name is the task's, upper case)."""

    @property
    def task_name(self) -> str:
        return self.name.lower()

    @property
    def options(self) -> MhMujocoTaskConfig:
        options = MhMujocoTaskConfig(**self.config)
        if options.backend not in BACKENDS:
            raise ValueError(
                f"unknown task.backend {options.backend!r}; valid: {', '.join(BACKENDS)}"
            )
        return options

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device
    ) -> Callable[[], EnvBase]:
        options, name = self.options, self.task_name
        if options.backend == "batched":
            from mh_mujoco.torchrl import RealLevelTorchEnv

            return lambda: RealLevelTorchEnv(
                name,
                num_envs=num_envs,
                seed=seed,
                continuous_actions=continuous_actions,
                max_steps=options.max_steps,
                device=device,
                nthread=options.nthread,
            )
        if not continuous_actions:
            raise ValueError(
                "the pettingzoo backend has continuous actions only; use task.backend=batched "
                "for algorithms with discrete actions"
            )
        from torchrl.envs.libs.pettingzoo import PettingZooWrapper

        from mh_mujoco.pettingzoo import parallel_env

        def make() -> EnvBase:
            env = parallel_env(name, max_cycles=options.max_steps, seed=seed)
            return PettingZooWrapper(
                env,
                group_map={"agents": list(env.possible_agents)},
                return_state=True,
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
        return flat_task(self.task_name, self.options.max_steps).episode_steps

    def has_render(self, env: EnvBase) -> bool:
        """Evaluation videos: the batched env renders (offscreen); BenchMARL's csv logger
        writes them as mp4 with torchvision, which the extra leaves out (PyPI's wheel is a CUDA
        build), so frames are rendered only where torchvision is installed."""
        has_torchvision = importlib.util.find_spec("torchvision") is not None
        return self.options.backend == "batched" and has_torchvision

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
        """Success, coverage and worst-goal distance over the episodes that ended in `batch`
        (at an episode's last step these are the episode's, docs/MODEL.md)."""
        done = batch.get(("next", "done")).reshape(-1)
        if not done.any():
            return {}
        figures = {}
        for key in GOAL_FIGURES:
            value = batch.get(("next", key), None)
            if value is None:  # the pettingzoo backend: every agent's info holds the figure
                value = batch.get(("next", "agents", "info", key))[..., 0]
            value = value.reshape(-1)[done].to(torch.float64)
            figures[f"collection/episode_end/{key}"] = value.mean().item()
        return figures


class _MhMujocoTaskBase(Task):
    """The Enum of the family's tasks, with its config from MhMujocoTaskConfig (no yaml)."""

    @staticmethod
    def associated_class():
        return MhMujocoClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with MhMujocoTaskConfig's defaults (or the options in the yaml at `path`)."""
        config = dataclasses.asdict(MhMujocoTaskConfig())
        if path is not None:
            from benchmarl.utils import _read_yaml_config

            config.update(_read_yaml_config(path))
        return self.get_task(config=config)


MhMujocoTask = _MhMujocoTaskBase("MhMujocoTask", [name.upper() for name in task_names()])
"""One member per task in `tasks/` (SPREAD_LOW, SPREAD_MID, ...)."""


def register() -> None:
    """Add the family to BenchMARL's task registry and its task configs to hydra's ConfigStore
    (group task/mh_mujoco), so `task=mh_mujoco/<task>` resolves. Safe to call again."""
    store = ConfigStore.instance()
    for task in MhMujocoTask:
        name = task.name.lower()
        task_config_registry[f"{ENV_NAME}/{name}"] = task
        store.store(group=f"task/{ENV_NAME}", name=name, node=MhMujocoTaskConfig)


def main(argv: list[str] | None = None) -> None:
    """BenchMARL's hydra entry point with this family registered (argv: hydra overrides)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not any(arg.split("=")[0].lstrip("+") == "experiment.loggers" for arg in args):
        args.insert(0, "experiment.loggers=[csv]")
    register()
    from benchmarl.run import hydra_experiment

    # hydra checks the task's options against MhMujocoTaskConfig; BenchMARL looks for its own
    # dataclass in benchmarl.environments and warns that it found none
    warnings.filterwarnings("ignore", message="TaskConfig python dataclass not found")

    sys.argv = [sys.argv[0], *args]
    hydra_experiment()


if __name__ == "__main__":
    main()
