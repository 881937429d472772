"""Run episodes of a policy on a batched env and summarise them (the `eval` figures)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mh_mujoco.env import HierarchyEnv

EVAL_SEED = 100_000
"""Test episodes start here; never used for training or selection."""
VALIDATION_SEED = 50_000
"""Validation episodes start here: the evaluations during training (`train --eval-every`), which
may select a run or a checkpoint. Their rounds' reset seeds VALIDATION_SEED, VALIDATION_SEED + 1,
... stay below EVAL_SEED (`validation_seeds`), so no validation episode is a test episode."""


def validation_seeds(episodes: int, num_envs: int) -> range:
    """The reset seeds of `episodes` validation episodes run in rounds of `num_envs` envs
    (`run_episodes` with seed VALIDATION_SEED); ValueError when they would reach EVAL_SEED."""
    seeds = range(VALIDATION_SEED, VALIDATION_SEED + -(-episodes // num_envs))
    if seeds.stop > EVAL_SEED:
        raise ValueError(
            f"{episodes} validation episodes in rounds of {num_envs} would use reset seeds up to "
            f"{seeds.stop - 1}, reaching the test episodes' seeds ({EVAL_SEED} on); at most "
            f"{(EVAL_SEED - VALIDATION_SEED) * num_envs} episodes"
        )
    return seeds


EPISODE_KEYS = (
    "return",
    "success",
    "coverage",
    "collisions",
    "obstacle_hits",
    "worst_goal_distance",
)
REPORT_RADII = (0.1, 0.2, 0.3)
"""Radii (m) at which `summarise` also reports success: 0.1 is the success radius of docs/MODEL.md; 0.2 is MPE's
0.1 occupancy radius scaled from its 2 m world to our 4 m arenas."""


def run_episodes(
    env: HierarchyEnv, policy, episodes: int, seed: int, on_step: Callable | None = None
) -> dict[str, np.ndarray]:
    """Run `episodes` episodes (in rounds of env.num_envs) with `policy` (reset(env), act(env)).

    Episode r of a round uses reset seed `seed + round`, so figures do not depend on wall time.
    Returns (episodes,) arrays of EPISODE_KEYS.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    results: dict[str, list[np.ndarray]] = {key: [] for key in EPISODE_KEYS}
    rounds = -(-episodes // env.num_envs)
    for r in range(rounds):
        env.reset(seed=seed + r)
        policy.reset(env)
        while True:
            step = env.step(policy.act(env))
            if on_step is not None:
                on_step(env, step)
            if step.episode_end:
                break
        for key in EPISODE_KEYS:
            results[key].append(step.episode[key])
    return {key: np.concatenate(value)[:episodes] for key, value in results.items()}


def summarise(results: dict[str, np.ndarray]) -> dict[str, float]:
    """The `eval --json` figures of per-episode results."""
    return {
        "success_rate": float(results["success"].mean()),
        "coverage": float(results["coverage"].mean()),
        "return_mean": float(results["return"].mean()),
        "return_std": float(results["return"].std()),
        "collisions_mean": float(results["collisions"].mean()),
        "obstacle_hits_mean": float(results["obstacle_hits"].mean()),
        "episodes": int(len(results["success"])),
        "worst_goal_distance_median_m": float(np.median(results["worst_goal_distance"])),
        **{
            f"success_rate_at_{radius:.1f}m": float(
                (results["worst_goal_distance"] <= radius).mean()
            )
            for radius in REPORT_RADII
        },
    }
