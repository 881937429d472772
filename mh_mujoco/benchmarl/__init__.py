"""The mh_mujoco tasks as a BenchMARL task family, `mh_mujoco/<task>` (every task in `tasks/`).

From the command line (BenchMARL's hydra entry point, with this family registered first):

    python -m mh_mujoco.benchmarl algorithm=mappo task=mh_mujoco/spread_low \\
        experiment.max_n_frames=120000 experiment.on_policy_n_envs_per_worker=60

Any BenchMARL algorithm (mappo, ippo, maddpg, masac, iddpg, isac, qmix, vdn, iql) and any of
BenchMARL's overrides apply. The task's options (`MhMujocoTaskConfig`, `task.<option>=...`):
`backend` ("batched": the batched TorchRL env `mh_mujoco.torchrl_env`, B = the experiment's
n_envs_per_worker in one call; "pettingzoo": the single-env PettingZoo adapter through
TorchRL's PettingZooWrapper, B copies in a SerialEnv, to compare), `max_steps` (episode length
in real steps), `nthread`, `num_robots`, `num_goals`, `arena` (a name or an .xml path) and
`options` (any other TaskSpec field: `+task.options.goal_order=matched`,
`+task.options.reward.target_bonus=1.0`); unset, each keeps the task's own value.
`cartesian_features` (default false; the batched backend only) appends `(d cos a, d sin a)` of
every (distance, angle) pair to the observation, as the project's learners do for their
networks (`Profile.cartesian_inputs`); the scoring hands a policy trained with it the same. The suite's
tasks ship a YAML (`conf/task/mh_mujoco/<task>.yaml`, `mh_mujoco.benchmarl.configs`) that
spells them out, as BenchMARL's task YAMLs do; `run.main` puts them on hydra's search path.
Unless the command names `experiment.loggers`, only the csv logger is used (BenchMARL's
default also wants wandb).

Logged beside BenchMARL's own (`mh_mujoco.benchmarl.evaluation`): success (at the task's
radius and at 0.1, 0.2 and 0.3 m), coverage and worst-goal distance of the episodes that
ended, as `collection/episode_end/<figure>` and, after each evaluation, `eval/<figure>`.
Evaluation videos are the batched env's own offscreen frames (`<run>/videos/`), written
through imageio where torchvision is missing.

Scoring on the suite: `python -m mh_mujoco.benchmarl.score EXPERIMENT` reloads an experiment's
checkpoint and scores its deterministic policy on the suite's fixed episodes by the project's
own evaluation (`mh_mujoco.benchmarl.score`); `tools/leaderboard.py` trains and scores the
leaderboard's `benchmarl/<algo>` cells with it.

From Python: `register()` adds the family to BenchMARL's registries, then
`MhMujocoTask.SPREAD_LOW.get_task()` (the shipped YAML's options, or the defaults) or
`.get_task({"num_robots": 4, ...})` is a TaskClass for `benchmarl.experiment.Experiment`;
pass `callbacks=[EvaluationFigures()]` for the evaluation figures. Needs the `torchrl` extra
and BenchMARL (`pip install --no-deps benchmarl==1.5.2`, README).
"""

from mh_mujoco.benchmarl.evaluation import EvaluationFigures, episode_figures
from mh_mujoco.benchmarl.run import main
from mh_mujoco.benchmarl.task import (
    BACKENDS,
    ENV_NAME,
    MhMujocoClass,
    MhMujocoTask,
    MhMujocoTaskConfig,
    register,
    task_spec,
)

__all__ = [
    "BACKENDS",
    "ENV_NAME",
    "EvaluationFigures",
    "MhMujocoClass",
    "MhMujocoTask",
    "MhMujocoTaskConfig",
    "episode_figures",
    "main",
    "register",
    "task_spec",
]
