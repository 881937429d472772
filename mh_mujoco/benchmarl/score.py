"""A BenchMARL-trained policy scored on the suite's fixed episodes by the project's evaluation.

    python -m mh_mujoco.benchmarl.score EXPERIMENT [--task TASK] [--episodes N] [--validation]

EXPERIMENT is what BenchMARL saved with `experiment.checkpoint_at_end=True` (or a
`checkpoint_interval`): a checkpoint `<experiment>/checkpoints/checkpoint_<frames>.pt`, the
experiment folder holding `config.pkl` and `checkpoints/` (its latest checkpoint is taken), or
the `experiment.save_folder` holding one such folder. The experiment is rebuilt from its own
`config.pkl` and checkpoint (`Experiment.reload_from_file`, on the CPU, writing nothing into its
folder), and its policy is run deterministically (`ExplorationType.DETERMINISTIC`, as BenchMARL
evaluates: no exploration noise, a stochastic actor's mode, greedy Q-values) as a batched
callable on PettingZoo observations through `mh_mujoco.scoring.score_policy` (with the
Cartesian features appended where the experiment trained with `task.cartesian_features=true`,
as its env gave them): the task's flat real level on the suite's episodes (rounds of min(64, N) environments, round r reset with seed
100000 + r), the figures of `mh-mujoco eval`. It prints one JSON object: those figures, the
algorithm, the training seed, the env frames and wall seconds of its training (the
checkpoint's `total_frames` and `total_time`: BenchMARL's iterations, its own evaluations
included) and `changes_from_published`, every setting of the experiment that differs from
BenchMARL's shipped YAML defaults for its algorithm (`experiment`, `algorithm`, `model` and
`critic_model`; settings that do not change training, such as loggers, evaluation, devices
and checkpointing, are left out), `task.cartesian_features` where it is true and
`task.global_state` where it is false.

The experiment must have trained a suite task as shipped (`task=mh_mujoco/<task>` with the
YAML's options; `--task` names the one expected); another task, or a suite task whose options
change it, is refused in one line, exit status 2, as is a path without a checkpoint.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import pickle
import re
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from mh_mujoco.cli_args import OneLineParser, fail, positive_int
from mh_mujoco.errors import UserError

CHECKPOINT = re.compile(r"checkpoint_(\d+)\.pt")
CONFIG_ITEMS = (
    "task",
    "task_config",
    "algorithm_config",
    "model_config",
    "seed",
    "experiment_config",
    "critic_model_config",
)
"""What BenchMARL pickles into an experiment's config.pkl, in order (then its callbacks)."""
NOT_TRAINING = frozenset(
    {
        "sampling_device",
        "train_device",
        "buffer_device",
        "parallel_collection",
        "max_n_iters",
        "max_n_frames",
        "evaluation",
        "render",
        "evaluation_interval",
        "evaluation_episodes",
        "evaluation_deterministic_actions",
        "evaluation_static",
        "loggers",
        "project_name",
        "wandb_extra_kwargs",
        "create_json",
        "save_folder",
        "restore_file",
        "restore_map_location",
        "checkpoint_interval",
        "checkpoint_at_end",
        "keep_checkpoints_num",
        "exclude_buffer_from_checkpoint",
    }
)
"""ExperimentConfig fields that do not change what is trained: the budget (recorded as the
cell's frames), BenchMARL's own evaluations (run under a local seed), logging, devices and
checkpointing."""
RELOAD_PATCH = {
    "loggers": [],
    "create_json": False,
    "render": False,
    "sampling_device": "cpu",
    "train_device": "cpu",
    "buffer_device": "cpu",
    "restore_map_location": "cpu",
    "on_policy_n_envs_per_worker": 1,
    "off_policy_n_envs_per_worker": 1,
    "evaluation_episodes": 1,
}
"""The experiment config as the policy is rebuilt: on the CPU, logging nothing, the fewest
environments BenchMARL builds beside the policy (they hold no trained state)."""


def find_checkpoint(path: Path | str) -> Path:
    """The checkpoint of `path` (a .pt file, an experiment folder, or a save folder holding one
    experiment); UserError saying what was found and what is expected."""
    path = Path(path)
    expected = (
        "give a BenchMARL checkpoint (<experiment>/checkpoints/checkpoint_<frames>.pt), its "
        "experiment folder or the save folder holding it (train with "
        "experiment.checkpoint_at_end=True)"
    )
    if not path.exists():
        raise UserError(f"{path}: no such file or folder; {expected}")
    if path.is_file():
        if CHECKPOINT.fullmatch(path.name) is None or path.parent.name != "checkpoints":
            raise UserError(f"{path}: not a BenchMARL checkpoint; {expected}")
        return path
    folders = [path] if (path / "config.pkl").is_file() else []
    folders = folders or sorted(p.parent for p in path.glob("*/config.pkl"))
    if len(folders) > 1:
        names = ", ".join(folder.name for folder in folders)
        raise UserError(f"{path} holds {len(folders)} experiments ({names}); name one of them")
    found = (
        [
            p
            for p in (folders[0] / "checkpoints").glob("checkpoint_*.pt")
            if CHECKPOINT.fullmatch(p.name)
        ]
        if folders
        else []
    )
    if not found:
        raise UserError(f"{path}: no BenchMARL checkpoint there; {expected}")
    return max(found, key=lambda p: int(CHECKPOINT.fullmatch(p.name).group(1)))  # type: ignore[union-attr]


def read_config(checkpoint: Path) -> dict[str, Any]:
    """The experiment's config.pkl (CONFIG_ITEMS), without building anything."""
    config_file = checkpoint.parent.parent / "config.pkl"
    if not config_file.is_file():
        raise UserError(f"{checkpoint}: no config.pkl beside its checkpoints/ folder")
    try:
        with config_file.open("rb") as f:
            items = [pickle.load(f) for _ in CONFIG_ITEMS]
    except Exception as exc:  # a truncated file, or a task of a library not installed here
        raise UserError(f"{config_file}: not a readable BenchMARL config ({exc!r})") from None
    return dict(zip(CONFIG_ITEMS, items, strict=True))


def check_task(config: dict[str, Any], expected: str | None) -> str:
    """The suite task the experiment trained; UserError for another task, a suite task whose
    options change it, or not `expected`."""
    from mh_mujoco.benchmarl.task import ENV_NAME, MhMujocoClass
    from mh_mujoco.suite import suite_names, suite_task
    from mh_mujoco.task import load_task

    if expected is not None:
        suite_task(expected)  # UserError listing the suite's tasks
    task = config["task"]
    valid = f"the suite's tasks: {', '.join(f'{ENV_NAME}/{name}' for name in suite_names())}"
    if not isinstance(task, MhMujocoClass):
        name = f"{task.env_name()}/{task.name.lower()}" if hasattr(task, "env_name") else task
        raise UserError(f"the experiment trained {name}; scored are {valid}")
    name = task.task_name
    try:
        suite_task(name)
    except UserError:
        raise UserError(f"the experiment trained {ENV_NAME}/{name}; scored are {valid}") from None
    if expected is not None and name != expected:
        raise UserError(f"the experiment trained {ENV_NAME}/{name}, not {ENV_NAME}/{expected}")
    task.config = config["task_config"]
    trained, shipped = task.spec().to_dict(), load_task(name).flat().to_dict()
    changed = [key for key in shipped if trained.get(key) != shipped[key]]
    if changed:
        values = ", ".join(
            f"{key}={trained.get(key)!r} (the suite's {shipped[key]!r})" for key in changed
        )
        raise UserError(
            f"the experiment trained {ENV_NAME}/{name} with task options that change it: {values}; "
            "the suite's task is its shipped YAML's"
        )
    return name


def plain(value: Any) -> Any:
    """`value` as JSON can hold it (a class by its name)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [plain(item) for item in value]
    if isinstance(value, dict):
        return {str(key): plain(item) for key, item in value.items()}
    return getattr(value, "__name__", repr(value))


def changes_from_published(config: dict[str, Any]) -> dict[str, Any]:
    """{"<part>.<field>": value} of every training setting that differs from BenchMARL's
    shipped YAML defaults (an algorithm's, the experiment's, layers/mlp for both models)."""
    from benchmarl.experiment import ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    changes: dict[str, Any] = {}

    def compare(part: str, mine, published, skip=frozenset()) -> None:
        if type(mine) is not type(published):
            changes[part] = type(mine).__name__
            return
        for field in dataclasses.fields(published):
            value = getattr(mine, field.name)
            if field.name not in skip and value != getattr(published, field.name):
                changes[f"{part}.{field.name}"] = plain(value)

    algorithm = config["algorithm_config"]
    compare(
        "experiment", config["experiment_config"], ExperimentConfig.get_from_yaml(), NOT_TRAINING
    )
    compare("algorithm", algorithm, type(algorithm).get_from_yaml())
    compare("model", config["model_config"], MlpConfig.get_from_yaml())
    compare("critic_model", config["critic_model_config"], MlpConfig.get_from_yaml())
    if config["task_config"].get("cartesian_features", False):  # the task YAMLs' false
        changes["task.cartesian_features"] = True
    if not config["task_config"].get("global_state", True):  # the task YAMLs' true
        changes["task.global_state"] = False
    return changes


def algorithm_name(config: dict[str, Any]) -> str:
    """BenchMARL's name of the experiment's algorithm (mappo, iddpg, ...)."""
    return config["algorithm_config"].associated_class().__name__.lower()


def reload(checkpoint: Path):
    """The BenchMARL Experiment of `checkpoint`, rebuilt on the CPU (RELOAD_PATCH) with the
    trained weights; nothing is written into the experiment's folder."""
    from benchmarl.experiment import Experiment

    with (
        tempfile.TemporaryDirectory() as scratch,
        warnings.catch_warnings(),
        contextlib.redirect_stdout(io.StringIO()),  # BenchMARL prints that it reloaded
    ):
        warnings.simplefilter("ignore")
        try:
            experiment = Experiment.reload_from_file(
                str(checkpoint), experiment_patch={**RELOAD_PATCH, "save_folder": scratch}
            )
        except (RuntimeError, ValueError, KeyError, pickle.UnpicklingError, EOFError) as exc:
            raise UserError(f"{checkpoint}: BenchMARL cannot reload it ({exc!r})") from None
    if experiment.algorithm.has_rnn:
        raise UserError(f"{checkpoint}: a recurrent policy; scored are feed-forward ones (mlp)")
    return experiment


class BenchmarlPolicy:
    """The deterministic policy of a reloaded experiment as a batched callable on PettingZoo
    observations (`mh_mujoco.scoring`): {"robot_i": (B, D)} in, {"robot_i": (B, 5)} out. The
    policy sees them as its env gave them: with `nets.cartesian_features` appended where the
    experiment's task had `cartesian_features`."""

    batched = True

    def __init__(self, experiment):
        import torch

        task = experiment.task
        self.cartesian = bool(task.config.get("cartesian_features", False))
        self.rays = task.spec().tail_columns(0)
        """The values that end the observation after its pairs (the flat task's level 0)."""
        self.policy = experiment.policy
        self.continuous = experiment.continuous_actions
        (self.group,) = experiment.group_map
        self.agents = list(experiment.group_map[self.group])
        self.torch = torch

    def __call__(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        torch = self.torch
        obs = np.stack([observations[agent] for agent in self.agents], axis=1)  # (B, N, D)
        b, n = obs.shape[:2]
        observation = torch.as_tensor(obs, dtype=torch.float32)
        if self.cartesian:
            from mh_mujoco.learn.nets import cartesian_features

            observation = cartesian_features(observation, self.rays)
        agents = TensorDict({"observation": observation}, batch_size=(b, n))
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            out = self.policy(TensorDict({self.group: agents}, batch_size=(b,)))
        action = out.get((self.group, "action")).numpy()
        if not self.continuous and action.shape == (b, n):  # indices 0..4: one-hot 5-vectors
            action = np.eye(5)[action]
        return {agent: action[:, i].astype(np.float64) for i, agent in enumerate(self.agents)}


def inspect_experiment(path: Path | str, *, task: str | None = None) -> dict[str, Any]:
    """What the experiment at `path` is, read from its config.pkl without building it: its
    "checkpoint", "task" (a suite task, checked as `check_task` does), "algorithm",
    "training_seed" and "changes_from_published"."""
    checkpoint = find_checkpoint(path)
    config = read_config(checkpoint)
    return {
        "checkpoint": checkpoint,
        "task": check_task(config, task),
        "algorithm": algorithm_name(config),
        "training_seed": int(config["seed"]),
        "changes_from_published": changes_from_published(config),
    }


def score_experiment(
    path: Path | str,
    *,
    task: str | None = None,
    episodes: int | None = None,
    validation: bool = False,
) -> dict[str, Any]:
    """The scored evaluation of the experiment at `path` (see the module docstring): the
    `score_policy` figures on the first `episodes` (default all 200) of the suite's episodes
    (`validation`: of the validation episodes), with its training record."""
    import benchmarl

    from mh_mujoco.scoring import score_policy
    from mh_mujoco.suite import EVAL_EPISODES

    record = inspect_experiment(path, task=task)
    checkpoint = record["checkpoint"]
    experiment = reload(checkpoint)
    name = f"benchmarl/{record['algorithm']}"
    figures = score_policy(
        record["task"],
        BenchmarlPolicy(experiment),
        episodes or EVAL_EPISODES,
        name,
        validation=validation,
    )
    experiment.close()
    return {
        **figures,
        **record,
        "frames": int(experiment.total_frames),
        "train_wall_s": float(experiment.total_time),
        "checkpoint": str(checkpoint.resolve()),
        "benchmarl_version": getattr(benchmarl, "__version__", None),
    }


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m mh_mujoco.benchmarl.score", description=__doc__.splitlines()[0]
    )
    parser.add_argument("experiment", help="a checkpoint, its experiment folder or save folder")
    parser.add_argument("--task", default=None, help="the suite task it must have trained")
    parser.add_argument(
        "--episodes", type=positive_int, default=None, help="evaluation episodes (the suite's 200)"
    )
    parser.add_argument(
        "--validation",
        action="store_true",
        help="score on the validation episodes (reset seeds from 50000), to choose a "
        "configuration on; the leaderboard takes only the suite's test episodes",
    )
    args = parser.parse_args(argv)
    try:
        result = score_experiment(
            args.experiment, task=args.task, episodes=args.episodes, validation=args.validation
        )
    except UserError as exc:
        fail(str(exc))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
