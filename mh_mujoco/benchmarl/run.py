"""`python -m mh_mujoco.benchmarl`: BenchMARL's hydra command with the mh_mujoco family
registered, its YAMLs on hydra's search path and the `EvaluationFigures` callback installed."""

from __future__ import annotations

import sys
import warnings

from mh_mujoco.benchmarl.evaluation import EvaluationFigures
from mh_mujoco.benchmarl.task import register
from mh_mujoco.errors import UserError

SEARCH_PATH = "pkg://mh_mujoco.benchmarl.conf"
"""Where hydra finds the family's task YAMLs (`conf/task/mh_mujoco/<task>.yaml`)."""


def hydra_arguments(args: list[str]) -> list[str]:
    """`args` (hydra overrides) with csv logging unless they name `experiment.loggers`
    (BenchMARL's default also wants wandb) and with SEARCH_PATH in `hydra.searchpath`
    (added to a list the user gives)."""
    args = list(args)
    keys = [arg.split("=")[0].lstrip("+") for arg in args]
    if "experiment.loggers" not in keys:
        args.insert(0, "experiment.loggers=[csv]")
    if "hydra.searchpath" in keys:
        index = keys.index("hydra.searchpath")
        key, _, value = args[index].partition("=")
        entries = [entry for entry in value.strip().strip("[]").split(",") if entry.strip()]
        args[index] = f"{key}=[{','.join([*entries, SEARCH_PATH])}]"
    else:
        args.insert(0, f"hydra.searchpath=[{SEARCH_PATH}]")
    return args


def main(argv: list[str] | None = None) -> None:
    """BenchMARL's hydra entry point with this family registered (argv: hydra overrides)."""
    import hydra
    from benchmarl.hydra_config import load_experiment_from_hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import DictConfig, OmegaConf

    register()
    # hydra checks the task's options against MhMujocoTaskConfig; BenchMARL looks for its own
    # dataclass in benchmarl.environments and warns that it found none
    warnings.filterwarnings("ignore", message="TaskConfig python dataclass not found")

    @hydra.main(version_base=None, config_path="pkg://benchmarl.conf", config_name="config")
    def experiment(cfg: DictConfig) -> None:  # benchmarl.run.hydra_experiment, with callbacks
        choices = HydraConfig.get().runtime.choices
        task_name = choices["task"]
        print(f"\nAlgorithm: {choices['algorithm']}, Task: {task_name}")
        print("\nLoaded config:\n")
        print(OmegaConf.to_yaml(cfg))
        try:  # the task's options are checked as the experiment builds its envs
            built = load_experiment_from_hydra(cfg, task_name, callbacks=[EvaluationFigures()])
        except UserError as error:
            print(f"error: {error}", file=sys.stderr)
            sys.exit(2)
        built.run()

    args = hydra_arguments(sys.argv[1:] if argv is None else argv)
    sys.argv = [sys.argv[0], *args]
    experiment()
