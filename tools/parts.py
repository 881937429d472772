"""Train one level of MH-DDPG alone and measure it: the parts-up figures of docs/LOG.md.

    python tools/parts.py top TASK [--profile P] [--set key=value ...] [--task-set key=value ...]
        [--reward-set key=value ...] [--episodes 3200] [--seed 0] [--num-envs 64]
        [--eval-episodes 200] [--eval-every 0]
    python tools/parts.py level0 TASK [the same flags]
    python tools/parts.py stack TASK [--task-set key=value ...] [--levels 10x4:15]
        [--eval-episodes 200]

- `top`: only the top level learns; the levels below act with zero actions. In paper mode
  (`anchor=False`) the top level's MDP is kinematic and does not depend on them. Figure: *plan
  success*, the fraction of evaluation episodes whose top-level abstract robots cover every
  goal within the success radius after their H_{K-1} steps, and the plan's worst-goal distance.
- `level0`: only level 0 learns; the levels above act with uniform random actions in [0, 1]^5
  (subgoals drawn as an exploring top level draws them). Figure: *segment success*, the
  fraction of level-0 segments (H_0 real steps) that end with the robot within the success
  radius of its subgoal; the median tracking error there; obstacle contacts per episode.
  `--oracle` evaluates a scripted PD tracker at level 0 instead (no training): a reference
  for how many of these random subgoals a robot can reach in H_0 steps at all.
- `stack`: no training; a scripted stack on the task's own episodes, the ceiling of what its
  observations allow: each abstract robot moves straight at the first goal of its observation
  (with `--task-set goal_order=matched` its matched goal: the plan a perfect top level makes),
  and level 0 runs the PD tracker toward the first subgoal pair of its observation (with
  `--task-set subgoal_view=path` along the way round obstacles). Figures: success, plan
  success, segment success (each robot at the end of each segment), obstacle contacts.

`--set` overrides Profile fields, `--task-set` TaskSpec fields and `--reward-set` RewardSpec
fields (values parsed as int, float, None, True/False, else text). `--levels` replaces the
hierarchy: the horizons top first and the abstract levels' sensitivities top first, e.g.
`10x4:15` for H_1 = 10 steps of mu_1 = 15 over H_0 = 4 real steps (level 0 keeps its mu_0;
the paper's is `5x8:30`). Evaluation is
deterministic on the learned level, on episodes seeded from 100000 (the fixed levels' random
actions come from a generator seeded the same way). Prints one JSON object: the options, the
figures, the update rounds, the wall time and, with `--eval-every R`, a curve of the figure
every R training rounds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout

import mh_mujoco  # noqa: E402,F401  (sets MUJOCO_GL)
from mh_mujoco.errors import UserError  # noqa: E402
from mh_mujoco.evaluate import EVAL_SEED  # noqa: E402
from mh_mujoco.learn.mhddpg import run_episode  # noqa: E402
from mh_mujoco.learn.overrides import apply_overrides, parse_overrides  # noqa: E402
from mh_mujoco.learn.profiles import PROFILES  # noqa: E402
from mh_mujoco.learn.run import Run, episode_seed  # noqa: E402
from mh_mujoco.rewards import goal_distances  # noqa: E402
from mh_mujoco.sim.robots import action_from_command  # noqa: E402
from mh_mujoco.task import LevelSpec, TaskError, load_task  # noqa: E402


def parse_levels(text: str, level0: LevelSpec) -> tuple[LevelSpec, ...]:
    """'10x4:15' -> (LevelSpec(mu_0, 4), LevelSpec(15, 10)): horizons and the abstract levels'
    sensitivities, top first; level 0 keeps `level0`'s sensitivity. ValueError (or TaskError)
    on a malformed text."""
    horizons, _, mus = text.partition(":")
    form = "H_top x ... x H_0 : mu_top,..., e.g. 10x4:15"
    try:
        hs = [int(h) for h in horizons.split("x")]
        sens = [float(m) for m in mus.split(",")]
    except ValueError:
        raise ValueError(f"--levels must look like {form}, got {text!r}") from None
    if len(hs) < 2 or len(sens) != len(hs) - 1:
        raise ValueError(
            f"--levels needs one sensitivity per abstract level ({form}), got {text!r}"
        )
    specs = [LevelSpec(sensitivity=mu, horizon=h) for mu, h in zip(sens, hs[:-1], strict=True)]
    return (LevelSpec(sensitivity=level0.sensitivity, horizon=hs[-1]), *reversed(specs))


def fixed_levels(part: str, num_levels: int, rng: np.random.Generator) -> dict:
    """The levels that do not learn, each with its action function."""

    def zeros(obs: np.ndarray) -> np.ndarray:
        return np.zeros(obs.shape[:2] + (5,), np.float32)

    def uniform(obs: np.ndarray) -> np.ndarray:
        return rng.uniform(size=obs.shape[:2] + (5,)).astype(np.float32)

    if part == "top":
        return {k: zeros for k in range(num_levels - 1)}
    return {k: uniform for k in range(1, num_levels)}


def pd_tracker(obs: np.ndarray, gain: float = 4.0, damping: float = 0.8) -> np.ndarray:
    """A scripted level-0 reference: u = clip(gain * e - damping * v) toward the own subgoal
    (e from the observation's first (distance, angle) pair), as the env's 5 values."""
    distance, angle = obs[..., 4], obs[..., 5]
    error = np.stack((distance * np.cos(angle), distance * np.sin(angle)), axis=-1)
    u = np.clip(gain * error - damping * obs[..., 2:4], -1.0, 1.0)
    zero = np.zeros_like(u[..., 0])
    parts = (zero, np.maximum(-u[..., 0], 0), np.maximum(u[..., 0], 0))
    parts += (np.maximum(-u[..., 1], 0), np.maximum(u[..., 1], 0))
    return np.stack(parts, axis=-1).astype(np.float32)


def straight_planner(step_size: float):
    """A scripted abstract level: each robot moves straight at the first goal (or subgoal) of
    its observation, as far as a step allows (a full step along the larger axis)."""

    def act(obs: np.ndarray) -> np.ndarray:
        distance, angle = obs[..., 4], obs[..., 5]
        u = np.stack((np.cos(angle), np.sin(angle)), axis=-1) * (distance / step_size)[..., None]
        return action_from_command(u / np.maximum(1.0, np.abs(u).max(-1, keepdims=True)))

    return act


def evaluate(run: Run, part: str, episodes: int, oracle: bool = False) -> dict:
    """The part's figure on `episodes` deterministic evaluation episodes."""
    env, learner = run.env, run.learner
    radius = env.task.success_radius
    rounds = -(-episodes // env.num_envs)
    plan, segment, contacts, success = [], [], [], []
    for r in range(rounds):
        rng = np.random.default_rng(EVAL_SEED + r)
        fixed = fixed_levels(part, env.num_levels, rng)
        if oracle or part == "stack":
            fixed[0] = pd_tracker
        if part == "stack":
            fixed.update(
                {
                    k: straight_planner(env.abstract[k - 1].step_size)
                    for k in range(1, env.num_levels)
                }
            )
        env.reset(seed=EVAL_SEED + r)
        while True:
            level = env.acting_level
            obs = env.observe(level)
            action = fixed[level](obs) if level in fixed else learner.act(level, obs, False, None)
            step = env.step(action)
            if step.level == 0 and step.segment_end and part in ("level0", "stack"):
                error = np.linalg.norm(env.real.positions() - env.subgoals[0], axis=-1)
                segment.append(error.ravel())
            if step.episode_end:
                contacts.append(step.episode["obstacle_hits"])
                success.append(step.episode["success"])
                if part in ("top", "stack"):
                    top = env.abstract[-1].positions
                    plan.append(goal_distances(top, env.goals).min(axis=1).max(axis=1))
                break
    if part == "top":
        worst = np.concatenate(plan)[:episodes]
        return {
            "plan_success": float((worst <= radius).mean()),
            "plan_worst_goal_median_m": float(np.median(worst)),
        }
    errors = np.concatenate(segment)
    if part == "stack":
        worst = np.concatenate(plan)[:episodes]
        return {
            "success": float(np.concatenate(success)[:episodes].mean()),
            "plan_success": float((worst <= radius).mean()),
            "segment_success": float((errors <= radius).mean()),
            "obstacle_hits_mean": float(np.concatenate(contacts)[:episodes].mean()),
        }
    return {
        "segment_success": float((errors <= radius).mean()),
        "tracking_error_median_m": float(np.median(errors)),
        "obstacle_hits_mean": float(np.concatenate(contacts)[:episodes].mean()),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=("top", "level0", "stack"))
    parser.add_argument("task")
    parser.add_argument("--profile", default="paper", choices=sorted(PROFILES))
    parser.add_argument("--set", dest="profile_set", action="append", default=[])
    parser.add_argument("--task-set", action="append", default=[])
    parser.add_argument("--reward-set", action="append", default=[])
    parser.add_argument("--episodes", type=int, default=3200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--levels", help="the hierarchy, e.g. 10x4:15 (H_1 x H_0 : mu_1)")
    parser.add_argument("--eval-every", type=int, default=0, help="training rounds (0: end only)")
    parser.add_argument(
        "--oracle",
        action="store_true",
        help="level0 only: no training; level 0 runs the scripted PD tracker (a reference)",
    )
    args = parser.parse_args()
    if args.oracle and args.part != "level0":
        parser.error("--oracle is for the level0 part")
    if args.oracle or args.part == "stack":
        args.episodes, args.eval_every = 0, 0
    torch.set_num_threads(1)

    try:
        changes = {
            **parse_overrides(args.profile_set),
            **{f"reward.{k}": v for k, v in parse_overrides(args.reward_set).items()},
            **{f"task.{k}": v for k, v in parse_overrides(args.task_set).items()},
        }
        profile, task = apply_overrides(PROFILES[args.profile], load_task(args.task), changes)
    except UserError as err:
        print(f"error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    if args.levels:
        try:
            task = dataclasses.replace(task, levels=parse_levels(args.levels, task.levels[0]))
        except (ValueError, TaskError) as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    run = Run(task, "mhddpg", profile, args.seed, args.num_envs)
    noise_rng = np.random.default_rng(args.seed)
    fixed = fixed_levels(args.part, run.env.num_levels, noise_rng)
    rounds = -(-args.episodes // args.num_envs)
    curve = []
    start = time.perf_counter()
    for r in range(rounds):
        run_episode(
            run.env,
            run.learner,
            seed=episode_seed(args.seed, r),
            explore=True,
            generator=run.noise,
            learning=run.learning,
            sample_rng=run.sample_rng,
            fixed_levels=fixed,
        )
        if args.eval_every and (r + 1) % args.eval_every == 0 and r + 1 < rounds:
            curve.append({"episodes": (r + 1) * args.num_envs, **evaluate(run, args.part, 64)})
            print(json.dumps(curve[-1]), file=sys.stderr, flush=True)
    wall = time.perf_counter() - start
    result = {
        "part": args.part,
        "task": task.name,
        "profile": args.profile,
        "profile_set": parse_overrides(args.profile_set),
        "task_set": parse_overrides(args.task_set),
        "reward_set": parse_overrides(args.reward_set),
        "levels": [[level.horizon, level.sensitivity] for level in task.levels],
        "seed": args.seed,
        "episodes": rounds * args.num_envs,
        "updates": list(run.learning.updates),
        "train_wall_s": round(wall, 1),
        "oracle": args.oracle,
        **evaluate(run, args.part, args.eval_episodes, args.oracle),
        "curve": curve,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
