"""`python -m mh_mujoco.benchmarl`: BenchMARL's hydra command with the mh_mujoco family
registered, its YAMLs on hydra's search path and the `EvaluationFigures` callback installed."""

from __future__ import annotations

import sys
import warnings

from mh_mujoco.benchmarl.evaluation import EvaluationFigures
from mh_mujoco.benchmarl.task import CONF_DIR, register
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


def check_overrides(args: list[str]) -> None:
    """Compose BenchMARL's configuration from `args` (as `hydra_arguments` gives them) before
    anything runs; UserError with one line where hydra would print a page and exit 1: an
    unknown algorithm or task (with the valid ones), a key the configuration lacks, a value
    of the wrong type."""
    from hydra import compose, initialize_config_module
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    register()  # the family's schema, which its YAMLs name
    GlobalHydra.instance().clear()
    try:
        with initialize_config_module(config_module="benchmarl.conf", version_base=None):
            compose(config_name="config", overrides=args, return_hydra_config=True)
    except (HydraException, OmegaConfBaseException) as exc:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        cause = exc.__cause__
        if cause is not None and str(cause).strip():
            message += f" ({str(cause).strip().splitlines()[0]})"
        # hydra lists a group's YAMLs beside the schemas registered for them (`*_config`)
        options = [o for o in getattr(exc, "options", None) or [] if not o.endswith("_config")]
        if "Could not find 'task/mh_mujoco/" in message:
            options = [
                f"mh_mujoco/{path.stem}"
                for path in (CONF_DIR / "task" / "mh_mujoco").glob("*.yaml")
            ]
        if options:
            message += f"; valid: {', '.join(sorted(options))}"
        raise UserError(message) from None
    finally:
        GlobalHydra.instance().clear()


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
    try:
        check_overrides(args)
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    sys.argv = [sys.argv[0], *args]
    experiment()
