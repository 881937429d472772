"""A run dir's trained policy, loaded for evaluation, rollouts and the demo."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco.errors import UserError


class GreedyPolicy:
    """A trained learner as a `mh_mujoco.evaluate` policy: each actor's deterministic action
    (softmax of the logits, or the tanh head's u), no noise, every level acting with its own
    actors."""

    def __init__(self, learner) -> None:
        self.learner = learner

    def reset(self, env) -> None:
        """Nothing to plan."""

    def act(self, env) -> np.ndarray:
        """(B, N, 5) actions of the acting level."""
        level = env.acting_level
        return self.learner.act(level, env.observe(level), explore=False, generator=None)


@dataclass(frozen=True)
class RunPolicy:
    """What `load_run_policy` returns.

    Attributes:
        env: a fresh env of the run's task (hierarchical for mhddpg, flat otherwise).
        policy: the GreedyPolicy of the latest checkpoint.
        task, algo: the run's task name and algorithm.
        checkpoint: the checkpoint file used.
        trained_episodes: episodes the checkpoint had trained.
    """

    env: object
    policy: GreedyPolicy
    task: str
    algo: str
    checkpoint: Path
    trained_episodes: int
    exported: bool = False
    """A weights-only copy (`learn.export`), e.g. a bundled policy."""


def load_run_policy(run_dir: Path, num_envs: int, seed: int, arena: str | None = None) -> RunPolicy:
    """The deterministic policy of a run dir's latest checkpoint, with an env to run it in.

    Args:
        arena: run the run's task with only its arena replaced (`mh_mujoco.arenas.with_arena`:
            a name in assets/arenas/ or an .xml path); None: the run's own arena.

    Raises:
        UserError: not a run dir, an unreadable config, no checkpoint, or a checkpoint that is
            corrupt or does not match the config; with `arena`, an arena that breaks a rule or
            whose observations would not fit the networks.
    """
    import mh_mujoco
    from mh_mujoco.learn.mhddpg import make_learner
    from mh_mujoco.learn.run_checks import read_stored_run
    from mh_mujoco.learn.rundir import latest_checkpoint, load_checkpoint

    run_dir = Path(run_dir)
    stored = read_stored_run(run_dir)
    task, profile, algo = stored.task, stored.profile, stored.algo
    if arena is not None:
        from mh_mujoco.arenas import with_arena

        task = with_arena(task, arena)
    latest = latest_checkpoint(run_dir / "checkpoints")
    if latest is None:
        raise UserError(f"{run_dir / 'checkpoints'} holds no checkpoint")
    state = load_checkpoint(latest)
    env = mh_mujoco.make_env(task, num_envs=num_envs, seed=seed, flat=algo != "mhddpg")
    obs_dims = [env.obs_dim(k) for k in range(env.num_levels)]
    rays = [env.tail_count(k) for k in range(env.num_levels)]
    stored_learner = state.get("learner") if isinstance(state, dict) else None
    stored_model = stored_learner.get("model") if isinstance(stored_learner, dict) else None
    if arena is not None and isinstance(stored_model, dict):
        check_inputs_fit(stored_model, obs_dims, rays, profile, arena)
    learner = make_learner(
        algo,
        num_agents=env.num_robots,
        obs_dims=obs_dims,
        profile=profile,
        generator=None,
        rays=rays,
    )
    try:
        learner.load_state_dict(state["learner"]["model"])
    except (KeyError, TypeError, RuntimeError, ValueError) as exc:
        raise UserError(f"checkpoint {latest} does not match the run's config ({exc})") from exc
    return RunPolicy(
        env=env,
        policy=GreedyPolicy(learner),
        task=task.name,
        algo=algo,
        checkpoint=latest,
        trained_episodes=int(state["episodes"]),
        exported=bool(state.get("exported", False)),
    )


def check_inputs_fit(
    model: dict, obs_dims: list[int], rays: list[int], profile, arena: str
) -> None:
    """Refuse (UserError) an arena whose observations would not fit a checkpoint's networks:
    level k's actor input width (`levels.k.actor.weights.0`, shape (G, H, D)) against the
    width the env's D_k observation gives the networks (`nets.cartesian_dim` with cartesian
    inputs)."""
    from mh_mujoco.learn.nets import cartesian_dim

    for level, (dim, count) in enumerate(zip(obs_dims, rays, strict=True)):
        weights = model.get(f"levels.{level}.actor.weights.0")
        if weights is None or not hasattr(weights, "shape"):
            continue  # an unknown layout: load_state_dict reports it
        expected = int(weights.shape[-1])
        width = cartesian_dim(dim, count) if profile.cartesian_inputs else dim
        if width != expected:
            raise UserError(
                f"arena {arena}: level {level}'s observations would give the networks {width} "
                f"inputs ({dim} values), but the checkpoint's networks take {expected}"
            )
