"""Where an MH-DDPG policy loses its goals: the top level's plan, or level 0's tracking of it.

    python tools/diagnose_hierarchy.py RUN_DIR [--episodes 200] [--seed 100000] [--arena NAME|FILE.xml]

At the last real step of each evaluation episode (deterministic policy) it measures
- plan: max_j min_i d(abstract robot i, goal j), the worst goal the top level's own robots leave;
- tracking: mean_i d(real robot i, its subgoal), level 0's error against the last subgoal;
- real: max_j min_i d(real robot i, goal j), the figure success is judged on;
- and the fraction of episodes whose abstract robots cover all goals within the success radius.
Over the whole episode it also measures
- tracking_segments: d(real robot i, its subgoal) at the end of every level-0 segment (every
  robot, every segment), the tracking error of the obstacle-feature comparison (docs/RESULTS.md);
- tracking_last_segment: per robot, level 0's last segment split by where the robot started
  it: "settled" (already within the success radius of its last subgoal) or "moved" (still
  on its way to it); each with its share of the robots, the fraction of
  them that end within the radius, and the fraction of those that miss which end touching
  another robot (centres within two robot radii and 1 cm: blocked by a robot);
- obstacle_hits and collisions: per episode, as `mh-mujoco eval` counts them;
- failures (`real_failures`, and `plan_failures` for the abstract robots): why an episode that
  fails fails, judged at its last step by the minimax matching of robots to goals (each goal
  its own robot, the largest distance as small as it can be):
  - imprecise: every goal has its own robot within `--near` (0.3 m), just not within the
    success radius;
  - doubled: a goal has no robot within `--near` while another goal has two or more
    (two robots went for one goal);
  - stranded: a goal has no robot within `--near` and no goal has two (a robot stopped between
    goals or behind an obstacle).
  Fractions of all episodes; with `success` they sum to 1.
Prints one JSON object. For a flat run dir (DDPG, MADDPG) only `real` and `real_failures` are printed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import mh_mujoco  # noqa: E402,F401  (sets MUJOCO_GL)
from mh_mujoco.evaluate import EVAL_SEED  # noqa: E402
from mh_mujoco.learn.policy import load_run_policy  # noqa: E402
from mh_mujoco.policies import assign_goals  # noqa: E402
from mh_mujoco.rewards import goal_distances  # noqa: E402
from mh_mujoco.sim.robots import ROBOT_RADIUS  # noqa: E402


def failure_modes(distances: np.ndarray, radius: float, near: float = 0.3) -> dict[str, float]:
    """(E, N, M) robot-goal distances at the last step -> fractions of the E episodes that
    succeed or fail as imprecise / doubled / stranded (the module docstring says which is which)."""
    success = distances.min(axis=1).max(axis=1) <= radius
    goal_of = assign_goals(distances)  # (E, N) minimax matching, -1 for a spare robot
    matched = np.take_along_axis(distances, np.maximum(goal_of, 0)[..., None], axis=2)[..., 0]
    matched = np.where(goal_of >= 0, matched, 0.0)
    imprecise = ~success & (matched.max(axis=1) <= near)
    crowded = ((distances <= near).sum(axis=1) >= 2).any(axis=1)  # a goal with 2+ robots near
    far = ~success & ~imprecise
    return {
        "success": float(success.mean()),
        "imprecise": float(imprecise.mean()),
        "doubled": float((far & crowded).mean()),
        "stranded": float((far & ~crowded).mean()),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=EVAL_SEED)
    parser.add_argument(
        "--arena",
        default=None,
        help="the run's task in another arena (as `mh-mujoco eval --arena`)",
    )
    parser.add_argument(
        "--near", type=float, default=0.3, help="the distance (m) the failure modes call near"
    )
    args = parser.parse_args()
    if not args.near > 0:
        parser.error(f"--near must be a positive distance in metres, got {args.near}")
    loaded = load_run_policy(
        args.run_dir, num_envs=min(64, args.episodes), seed=args.seed, arena=args.arena
    )
    env, policy = loaded.env, loaded.policy
    radius = env.task.success_radius
    plan, tracking, real, segments, hits, collisions = [], [], [], [], [], []
    last_start, last_end = [], []  # (B, N) each robot's distance to its last subgoal
    last_touching = []  # (B, N) whether the robot ends touching another
    real_pairs, plan_pairs = [], []  # (B, N, M) robot-goal distances at the last step
    rounds = -(-args.episodes // env.num_envs)
    for r in range(rounds):
        env.reset(seed=args.seed + r)
        policy.reset(env)
        segment_start = env.real.positions().copy()
        while True:
            before_end = None
            if env.acting_level == 0 and env.num_levels > 1:
                before_end = (env.abstract[0].positions.copy(), env.subgoals[0].copy())
            level = env.acting_level
            step = env.step(policy.act(env))
            if level == 0 and step.segment_end and env.num_levels > 1:
                segments.append(np.linalg.norm(env.real.positions() - env.subgoals[0], axis=-1))
            if level > 0:  # an upper level's step: level 0's next segment starts here
                segment_start = env.real.positions().copy()
            if step.episode_end:
                hits.append(step.episode["obstacle_hits"])
                collisions.append(step.episode["collisions"])
                break
        positions = env.real.positions()
        real_pairs.append(goal_distances(positions, env.goals))
        real.append(real_pairs[-1].min(axis=1).max(axis=1))
        if before_end is not None:
            abstract, subgoal = before_end
            plan_pairs.append(goal_distances(abstract, env.goals))
            plan.append(plan_pairs[-1].min(axis=1).max(axis=1))
            tracking.append(np.linalg.norm(positions - subgoal, axis=-1).mean(axis=1))
            last_start.append(np.linalg.norm(segment_start - subgoal, axis=-1))
            last_end.append(np.linalg.norm(positions - subgoal, axis=-1))
            apart = goal_distances(positions, positions) + np.diag(np.full(env.num_robots, np.inf))
            last_touching.append(apart.min(axis=2) <= 2 * ROBOT_RADIUS + 0.01)
    result: dict = {"run_dir": str(args.run_dir), "task": loaded.task, "algo": loaded.algo}
    result["arena"] = args.arena or loaded.env.task.arena

    def describe(values: list[np.ndarray]) -> dict:
        v = np.concatenate(values)[: args.episodes]
        return {"median_m": float(np.median(v)), "within_radius": float((v <= radius).mean())}

    result["real_worst_goal"] = describe(real)
    result["real_failures"] = failure_modes(
        np.concatenate(real_pairs)[: args.episodes], radius, args.near
    )
    result["obstacle_hits_mean"] = float(np.concatenate(hits)[: args.episodes].mean())
    result["collisions_mean"] = float(np.concatenate(collisions)[: args.episodes].mean())
    if plan:
        result["plan_worst_goal"] = describe(plan)
        result["plan_failures"] = failure_modes(
            np.concatenate(plan_pairs)[: args.episodes], radius, args.near
        )
        result["tracking_mean"] = describe(tracking)
        # rounds x S segment ends of (B, N) -> (episodes, S, N), episodes in eval order
        per_segment = np.stack(segments).reshape(rounds, -1, env.num_envs, env.num_robots)
        per_segment = np.moveaxis(per_segment, 2, 1).reshape(
            rounds * env.num_envs, -1, env.num_robots
        )[: args.episodes]
        result["tracking_segments"] = {
            "median_m": float(np.median(per_segment)),
            "mean_m": float(per_segment.mean()),
            "within_radius": float((per_segment <= radius).mean()),
        }
        start = np.concatenate(last_start)[: args.episodes].ravel()
        end = np.concatenate(last_end)[: args.episodes].ravel()
        touching = np.concatenate(last_touching)[: args.episodes].ravel()

        def last_segment(group: np.ndarray) -> dict:
            missed = group & (end > radius)
            return {
                "share": float(group.mean()),
                "within_radius": float((end[group] <= radius).mean()) if group.any() else None,
                "missed_touching_a_robot": float(touching[missed].mean()) if missed.any() else None,
            }

        result["tracking_last_segment"] = {
            "settled": last_segment(start <= radius),
            "moved": last_segment(start > radius),
        }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
