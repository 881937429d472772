"""HierarchyEnv: the batched K-level environment of docs/MODEL.md.

Level 0 is the real MuJoCo level, levels 1..K-1 are kinematic abstract levels. Levels act in
the order of the paper's Algorithm 1: the top level acts, its next abstract positions become the
subgoals of the level below, which then runs H_{k-1} steps, and so on down to the real robots.
All B environments run in lockstep (episodes have the same fixed length T), so one `step` call
advances one level of every environment.

Observation of robot i at level k (float32, D_k = 4 + 2 G_k + 2 (N - 1) [+ R]):
    [x, y, vx, vy, (distance, angle) to each of the level's G_k targets, (distance, angle) to each
    other robot of the level, [R range readings]]. Targets are the task goals at the top level
    (G = M) and the N subgoals below it, robot i's own subgoal first. Other robots are in the
    order i+1, ..., i-1. The R range readings (`TaskSpec.sensing`, off by default) end the
    observation of the levels that sense.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mh_mujoco import rewards
from mh_mujoco.abstract import AbstractLevel
from mh_mujoco.sim.arena import load_arena
from mh_mujoco.sim.geodesic import GoalDistance
from mh_mujoco.sim.grid import free_space_grid
from mh_mujoco.sim.rays import SENSOR_HEIGHT, RaySensor
from mh_mujoco.sim.real import RealLevel, RealStep
from mh_mujoco.sim.robots import ACTION_DIM, check_actions
from mh_mujoco.sim.scene import compose_scene
from mh_mujoco.task import TaskSpec, load_task


@dataclass(frozen=True)
class LevelStep:
    """One step of one level, for every environment (leading dims B, N).

    Attributes:
        level: the level that stepped.
        obs: (B, N, D_k) what its policy saw.
        action: (B, N, 5) what it did (clipped to [0, 1]).
        reward: (B, N) float32.
        next_obs: (B, N, D_k) after the step (before any later subgoal change).
        segment_end: this was the level's H_k-th step under the current step of the level above.
        episode_end: the episode's last real step has been taken; call reset().
        episode: at episode_end, per-env (B,) float64 arrays "return", "success", "coverage",
            "collisions", "obstacle_hits", "faults" (physics divergences recovered from by
            re-spawning the robots); else None.
        info: scalar means of the reward terms, for logging.
    """

    level: int
    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    next_obs: np.ndarray
    segment_end: bool
    episode_end: bool
    episode: dict[str, np.ndarray] | None
    info: dict[str, float]


SLIDE_CLEARANCE_MARGIN = 0.02
"""m beyond the robot radius that "slide" abstract moves keep from obstacles and walls."""


def _other_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, N) own-first order and (N, N-1) others order: robot i sees i, i+1, ..., i-1."""
    rolled = (np.arange(n)[:, None] + np.arange(n)[None, :]) % n
    return rolled, rolled[:, 1:]


def polar(origins: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(B, N, 2) origins, (B, N, G, 2) targets -> (B, N, G, 2) (distance, angle)."""
    delta = targets - origins[:, :, None, :]
    return np.stack((np.linalg.norm(delta, axis=-1), np.arctan2(delta[..., 1], delta[..., 0])), -1)


class HierarchyEnv:
    """B environments x N robots x K levels. Build it with `make_env`."""

    def __init__(
        self,
        task: TaskSpec,
        *,
        num_envs: int,
        seed: int,
        nthread: int = 0,
        path_cache_mb: float | None = None,
    ):
        if not (isinstance(num_envs, int) and num_envs >= 1):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        self.task = task
        self.num_envs, self.num_robots, self.num_goals = num_envs, task.num_robots, task.num_goals
        self.num_levels = task.num_levels
        self.horizons = tuple(level.horizon for level in task.levels)
        self.episode_steps = task.episode_steps
        self.action_dim = ACTION_DIM
        self.arena = load_arena(task.arena_path())
        mu0 = task.levels[0].sensitivity
        self.scene = compose_scene(
            self.arena,
            task.robot,
            task.num_robots,
            task.num_goals,
            timestep=task.control_dt / task.physics_substeps,
        )
        self.real = RealLevel(
            self.scene,
            self.arena,
            num_envs=num_envs,
            mu0=mu0,
            substeps=task.physics_substeps,
            num_robots=task.num_robots,
            num_goals=task.num_goals,
            nthread=nthread,
        )
        top_speed = self.scene.robot.top_speed(mu0)
        # one free-space grid for "slide" abstract moves, the "geodesic" goal distance and
        # the "path" goal view
        slide = task.abstract_moves == "slide"
        self._geodesic = task.reward.goal_distance == "geodesic"
        self._path_view = task.goal_view == "path"
        self._subgoal_geodesic = task.reward.subgoal_distance == "geodesic"
        self._subgoal_path_view = task.subgoal_view == "path"
        uses_paths = (
            self._geodesic or self._path_view or self._subgoal_geodesic or self._subgoal_path_view
        )
        grid = None
        if slide or uses_paths:
            clearance = self.scene.robot.radius + SLIDE_CLEARANCE_MARGIN
            grid = free_space_grid(self.arena, clearance=clearance)
        free_space = grid if slide else None
        # path lengths to goals and subgoals (their fields cached), for distances and views
        self._paths = GoalDistance(grid, path_cache_mb) if uses_paths else None
        self.abstract = [
            AbstractLevel(
                num_envs=num_envs,
                num_robots=task.num_robots,
                bounds=self.arena.bounds,
                sensitivity_ratio=level.sensitivity / mu0,
                top_speed=top_speed,
                dt=task.control_dt,
                margin=self.scene.robot.radius,
                free_space=free_space,
            )
            for level in task.levels[1:]
        ]
        sensing = task.sensing
        self.sensing_levels = frozenset(sensing.levels if sensing.enabled else ())
        self.rays: RaySensor | None = None
        if self.sensing_levels:
            self.rays = RaySensor(
                self.real.batch,
                num_rays=sensing.num_rays,
                max_range=sensing.max_range,
                height=SENSOR_HEIGHT[task.robot],
                robot_bodies=self.scene.robot_body,
            )
        self._ray_cache: dict[int, np.ndarray] = {}
        self._own_first, self._others = _other_indices(task.num_robots)
        self.rng = np.random.default_rng(seed)
        self.goals = np.zeros((num_envs, task.num_goals, 2))
        # subgoals[k]: (B, N, 2) targets of level k < K-1, set by level k+1
        self.subgoals = [
            np.zeros((num_envs, task.num_robots, 2)) for _ in range(self.num_levels - 1)
        ]
        self._counts = np.zeros(self.num_levels, dtype=np.int64)
        self.acting_level = self.num_levels - 1
        self._needs_reset = True
        self._real_velocities = np.zeros((num_envs, task.num_robots, 2))
        # (level, obs) while nothing that level observes has changed since it was computed
        self._cached_obs: tuple[int, np.ndarray] | None = None

    # -- observations --------------------------------------------------------------------------
    def obs_dim(self, level: int) -> int:
        """D_k, the observation size of level k."""
        targets = self.num_goals if level == self.num_levels - 1 else self.num_robots
        return 4 + 2 * targets + 2 * (self.num_robots - 1) + self.tail_count(level)

    def obs_bounds(self, level: int) -> tuple[np.ndarray, np.ndarray]:
        """(D_k,) low and high of level k's observation: positions within the arena bounds
        (a real robot up to 1 m beyond them, where the env counts a fault), distances up to
        the bounds' diagonal plus that (3 times that for path lengths), angles in [-pi, pi],
        range readings and the heading's cosine and sine in [0, 1] and [-1, 1]; velocities are
        unbounded."""
        low, high = self.arena.bounds
        slack = 1.0 if level == 0 else 0.0
        reach = float(np.linalg.norm(high - low)) + 2 * slack
        rays = self.ray_count(level)
        heading = self.tail_count(level) - rays
        pairs = (self.obs_dim(level) - 4 - rays - heading) // 2
        targets = self.num_goals if level == self.num_levels - 1 else self.num_robots
        viewed = self._path_view if level == self.num_levels - 1 else self._subgoal_path_view
        # a path length is at most twice the diagonal (where no path exists) plus the way
        # from a blocked cell to the nearest free one
        path_reach = 3 * reach if viewed else reach
        distance_high = np.array([path_reach] * targets + [reach] * (pairs - targets))
        lows = [
            low - slack,
            [-np.inf, -np.inf],
            np.tile([0.0, -np.pi], pairs),
            np.zeros(rays),
            -np.ones(heading),
        ]
        pair_highs = np.stack((distance_high, np.full(pairs, np.pi)), axis=-1).reshape(-1)
        highs = [high + slack, [np.inf, np.inf], pair_highs, np.ones(rays), np.ones(heading)]
        return (
            np.concatenate(lows).astype(np.float32),
            np.concatenate(highs).astype(np.float32),
        )

    def ray_count(self, level: int) -> int:
        """R if level k senses range, else 0."""
        return self.task.sensing.num_rays if level in self.sensing_levels else 0

    def tail_count(self, level: int) -> int:
        """Values of level k's observation after its pairs (`TaskSpec.tail_columns`): the
        range readings, then at level 0 with `heading_view` the heading's cosine and sine."""
        return self.task.tail_columns(level)

    def ray_readings(self, level: int) -> np.ndarray:
        """(B, N, R) range readings of level k's robots now, in [0, 1] (`sim/rays.py`): real
        robots' rays turn with their heading; abstract robots' see obstacles and walls only."""
        if level not in self.sensing_levels or self.rays is None:
            raise ValueError(f"level {level} has no range sensing (TaskSpec.sensing.levels)")
        if level not in self._ray_cache:
            positions, _ = self.level_state(level)
            if level == 0:
                headings = self.real.headings() if self.scene.robot.free_joint else None
                see = self.task.sensing.see_robots
                self._ray_cache[0] = self.rays.read(positions, headings, see_robots=see)
            else:
                self._ray_cache[level] = self.rays.read(positions)
        return self._ray_cache[level]

    def level_state(self, level: int) -> tuple[np.ndarray, np.ndarray]:
        """(B, N, 2) positions and velocities of level k's robots."""
        if level == 0:
            return self.real.positions(), self._real_velocities
        abstract = self.abstract[level - 1]
        return abstract.positions, abstract.velocities

    def targets(self, level: int) -> np.ndarray:
        """(B, G_k, 2): the task goals at the top level, the subgoals below."""
        return self.goals if level == self.num_levels - 1 else self.subgoals[level]

    def observe(self, level: int) -> np.ndarray:
        """(B, N, D_k) float32 observation of level k (treat it as read-only)."""
        if not 0 <= level < self.num_levels:
            raise ValueError(f"level must be in [0, {self.num_levels - 1}], got {level}")
        if self._cached_obs is not None and self._cached_obs[0] == level:
            return self._cached_obs[1]
        positions, velocities = self.level_state(level)
        if level < self.num_levels - 1:
            pairs = self._subgoal_pairs(positions, self.targets(level))
        else:
            pairs = self._goal_pairs(positions, self.goals, own_goals=True)
        others = positions[:, self._others]  # (B, N, N-1, 2)
        parts = [
            positions,
            velocities,
            pairs.reshape(self.num_envs, self.num_robots, -1),
            polar(positions, others).reshape(self.num_envs, self.num_robots, -1),
        ]
        if level in self.sensing_levels:
            parts.append(self.ray_readings(level))
        if level == 0 and self.task.heading_view:
            heading = self.real.headings()
            parts.append(np.stack((np.cos(heading), np.sin(heading)), axis=-1))
        return np.concatenate(parts, axis=-1).astype(np.float32)

    def _goal_pairs(self, positions: np.ndarray, goals: np.ndarray, own_goals: bool) -> np.ndarray:
        """(B, N, M, 2): the goals' (distance, angle) pairs as each top-level robot at
        `positions` (B, N, 2) observes `goals` (B, M, 2), in the order of TaskSpec.goal_order:
        the straight line's, or with the "path" goal view the path length and the bearing of
        the way along the shortest path (`sim.geodesic`). `own_goals`: they are the env's
        goals (whose fields are set at reset), else any (a relabelled transition's)."""
        lengths = None
        if self._path_view:
            assert self._paths is not None
            lengths, way = self._paths.path(positions, None if own_goals else goals)
            pairs = np.stack((lengths, np.arctan2(way[..., 1], way[..., 0])), axis=-1)
        elif self._geodesic:
            assert self._paths is not None
            lengths = self._paths(positions) if own_goals else self._paths.to(positions, goals)
        order = self._goal_order(positions, goals, lengths if self._geodesic else None)
        if not self._path_view:
            pairs = polar(positions, np.broadcast_to(goals[:, None], order.shape + (2,)))
        return np.take_along_axis(pairs, order[..., None], axis=2)

    def _subgoal_pairs(self, positions: np.ndarray, subgoals: np.ndarray) -> np.ndarray:
        """(B, N, N, 2): the subgoals' (distance, angle) pairs as each robot of a lower level
        at `positions` observes them, its own first (TaskSpec.subgoal_view)."""
        if not self._subgoal_path_view:
            return polar(positions, subgoals[:, self._own_first])
        assert self._paths is not None
        lengths, way = self._paths.path(positions, subgoals)  # (B, N robots, N subgoals)
        pairs = np.stack((lengths, np.arctan2(way[..., 1], way[..., 0])), axis=-1)
        return np.take_along_axis(pairs, self._own_first[None, :, :, None], axis=2)

    def with_targets(self, level: int, obs: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """(T, N, D_k) float32: level k's observations `obs` (any T rows) as they read with
        `targets` (T, G_k, 2) in place of the targets they were made with: the targets' pairs
        (in TaskSpec.goal_order and goal_view at the top, subgoal_view below) recomputed from
        the positions in them; the rest (velocities, other robots, range readings) kept."""
        positions = np.asarray(obs[..., :2], np.float64)
        targets = np.asarray(targets, np.float64)
        if level == self.num_levels - 1:
            pairs = self._goal_pairs(positions, targets, own_goals=False)
        else:
            pairs = self._subgoal_pairs(positions, targets)
        out = np.array(obs, np.float32)
        columns = slice(4, 4 + 2 * pairs.shape[2])  # the targets' pairs (module docstring)
        out[..., columns] = pairs.reshape(len(positions), positions.shape[1], -1)
        return out

    def _own_subgoal_lengths(self, positions: np.ndarray, subgoals: np.ndarray) -> np.ndarray:
        """(B, N) each robot's path length to its own subgoal (the "geodesic" subgoal distance)."""
        assert self._paths is not None
        b, n = positions.shape[:2]
        one = self._paths.to(positions.reshape(b * n, 1, 2), subgoals.reshape(b * n, 1, 2))
        return one.reshape(b, n)

    def _goal_order(
        self, positions: np.ndarray, goals: np.ndarray, distances: np.ndarray | None
    ) -> np.ndarray:
        """(B, N, M) int: the goals in the order each top-level robot observes them
        (TaskSpec.goal_order). `distances`: the (B, N, M) robot-goal distances (None:
        straight)."""
        if self.task.goal_order == "matched":
            match = rewards.matching(positions, goals, distances)
            return match[:, self._own_first]  # robot i's matched goal, then i+1's, ..., i-1's
        if self.task.goal_order == "nearest":
            if distances is None:
                distances = rewards.goal_distances(positions, goals)
            return np.argsort(distances, axis=2, kind="stable")  # (B, N, M), nearest first
        shape = (len(goals), positions.shape[1], goals.shape[1])
        return np.broadcast_to(np.arange(goals.shape[1]), shape)

    def achieved_transition(
        self, level: int, start: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Level k > 0 re-synced now to where the level below got (as anchor mode re-syncs it
        before its next step), for a step of it that started with its robots at `start`
        (B, N, 2) (`Profile.upper_transitions`).

        Returns:
            (next_obs (B, N, D_k) float32, reward (B, N) float32, positions (B, N, 2)): the
            re-synced level's observation, the reward of a step from `start` that ended there
            (the "matched" term's matching at `start`, as `_step_matching`), and its robots'
            positions. Call it while the level's targets are still those of that step (before
            the level above steps again).
        """
        self._check_abstract(level)
        below, _ = self.level_state(level - 1)
        self.abstract[level - 1].reset(np.arange(self.num_envs), below)
        self._ray_cache.pop(level, None)
        if self._cached_obs is not None and self._cached_obs[0] == level:
            self._cached_obs = None
        positions = self.abstract[level - 1].positions.copy()
        reward = self._goal_reward(level, positions, self._matching_at(level, start))
        return self.observe(level), reward.astype(np.float32), positions

    def _check_abstract(self, level: int) -> None:
        if not 0 < level < self.num_levels:
            raise ValueError(
                f"level must be an abstract level in [1, {self.num_levels - 1}], got {level}"
            )

    # -- episode -------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode in every environment; returns the top level's observation."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        every = np.arange(self.num_envs)
        spawns = self.real.sample_spawns(self.rng, self.num_envs)
        self.goals = self.real.sample_goals(self.rng, self.num_envs, self.task.min_goal_separation)
        headings = (
            self.rng.uniform(-np.pi, np.pi, size=spawns.shape[:2])
            if self.scene.robot.free_joint
            else None
        )
        self.real.reset(every, spawns, self.goals, headings)
        if self._paths is not None:
            self._paths.set_goals(self.goals)
        self._real_velocities = np.zeros_like(spawns)
        for abstract in self.abstract:
            abstract.reset(every, spawns)
        for subgoal in self.subgoals:
            subgoal[:] = spawns
        self._counts[:] = 0
        self._cached_obs = None
        self._ray_cache.clear()
        self.acting_level = self.num_levels - 1
        self._totals = {
            name: np.zeros(self.num_envs)
            for name in ("return", "collisions", "obstacle_hits", "faults")
        }
        self._needs_reset = False
        self._enter(self.acting_level)
        return self.observe(self.acting_level)

    def restart(self, envs: np.ndarray) -> np.ndarray:
        """Start a new episode in environments `envs` (E,) alone, the others going on, in a
        one-level env (a flat task: several levels step in lockstep across the batch).

        The restarted envs draw spawns and goals from the env's Generator, as `reset` does;
        their episode totals start again. The step count is the batch's: this env still ends
        every episode at its own step T, so a caller that restarts envs keeps each one's clock
        (the TorchRL adapter builds the env open-ended and ends each episode itself).

        Returns:
            (B, N, D_0) float32: the observation of every environment now.
        """
        if self.num_levels != 1:
            raise ValueError(
                f"restart needs a one-level env (make_env(..., flat=True)); this one has "
                f"{self.num_levels} levels, which step in lockstep across the batch: use reset()"
            )
        if self._needs_reset:
            raise RuntimeError("call reset() before restart() (and after an episode ends)")
        ids = np.unique(np.asarray(envs, dtype=np.int64).reshape(-1))
        if len(ids) and not (0 <= ids[0] and ids[-1] < self.num_envs):
            raise ValueError(f"envs must be indices in [0, {self.num_envs - 1}], got {envs!r}")
        if len(ids):
            spawns = self.real.sample_spawns(self.rng, len(ids))
            goals = self.real.sample_goals(self.rng, len(ids), self.task.min_goal_separation)
            headings = (
                self.rng.uniform(-np.pi, np.pi, size=spawns.shape[:2])
                if self.scene.robot.free_joint
                else None
            )
            self.goals[ids] = goals
            self.real.reset(ids, spawns, goals, headings)
            if self._paths is not None:
                self._paths.set_goals(self.goals)
            self._real_velocities[ids] = 0.0
            for total in self._totals.values():
                total[ids] = 0.0
            self._cached_obs = None
            self._ray_cache.clear()
        return self.observe(0)

    def _enter(self, level: int) -> None:
        """Level k is about to act; in anchor mode it first re-syncs to the level below."""
        if self.task.anchor and level > 0:
            below, _ = self.level_state(level - 1)
            self.abstract[level - 1].reset(np.arange(self.num_envs), below)
            self._ray_cache.pop(level, None)

    def step(self, actions: np.ndarray) -> LevelStep:
        """Advance the acting level of every environment by one step with (B, N, 5) actions."""
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        level = self.acting_level
        obs = self.observe(level)
        self._cached_obs = None  # the step below changes what every level observes
        self._ray_cache.clear()
        if level == 0:
            reward, info, actions = self._step_real(actions)
        else:
            reward, info, actions = self._step_abstract(level, actions)
        next_obs = self.observe(level)
        self._counts[level] += 1
        segment_end = bool(self._counts[level] >= self.horizons[level])
        episode = None
        if level > 0:
            self.subgoals[level - 1] = self.abstract[level - 1].positions.copy()
            self._counts[level - 1] = 0
            self.acting_level = level - 1
            self._enter(level - 1)
        elif segment_end:
            above = 1
            while above < self.num_levels and self._counts[above] >= self.horizons[above]:
                above += 1
            if above == self.num_levels:
                episode = self._finish()
            else:
                self.acting_level = above
                self._enter(above)
        if self.acting_level == level and episode is None:
            self._cached_obs = (level, next_obs)
        return LevelStep(
            level=level,
            obs=obs,
            action=actions,
            reward=reward,
            next_obs=next_obs,
            segment_end=segment_end,
            episode_end=episode is not None,
            episode=episode,
            info=info,
        )

    def _step_real(self, actions: np.ndarray) -> tuple[np.ndarray, dict[str, float], np.ndarray]:
        actions = check_actions(actions, self.num_envs, self.num_robots)
        match = self._step_matching(0)
        result = self.real.step(actions)
        if result.faults.any():
            result = self._recover(result)
        self._real_velocities = result.velocities
        spec = self.task.reward
        penalty = rewards.contact_penalty(result.robot_contacts, result.obstacle_contacts, spec)
        task_term = rewards.task_goal_term(result.positions, self.goals, spec)
        goal_term = self._goal_reward(0, result.positions, match)
        reward = goal_term + penalty
        task_reward = spec.goal_weight * task_term[:, None] + penalty
        self._totals["return"] += task_reward.mean(axis=1)
        self._totals["collisions"] += result.robot_contacts.sum(axis=1) / 2  # pairs
        self._totals["obstacle_hits"] += result.obstacle_contacts.sum(axis=1)
        info = {
            "reward/goal": float(goal_term.mean()),
            "reward/contact": float(penalty.mean()),
            "contacts/robot": float(result.robot_contacts.mean()),
            "contacts/obstacle": float(result.obstacle_contacts.mean()),
        }
        return reward.astype(np.float32), info, actions

    def _recover(self, result: RealStep) -> RealStep:
        """Re-spawn the robots of envs whose physics diverged; the episode goes on (its goals
        stay) and is marked with a fault count. No contact penalty is charged for the step."""
        ids = np.flatnonzero(result.faults)
        spawns = self.real.sample_spawns(self.rng, len(ids))
        headings = None
        if self.scene.robot.free_joint:
            headings = self.rng.uniform(-np.pi, np.pi, size=spawns.shape[:2])
        self.real.reset(ids, spawns, self.goals[ids], headings)
        self._totals["faults"][ids] += 1
        robot, obstacle = result.robot_contacts.copy(), result.obstacle_contacts.copy()
        robot[ids], obstacle[ids] = 0, False
        return RealStep(
            self.real.positions(), self.real.velocities(), robot, obstacle, result.faults
        )

    def _step_abstract(
        self, level: int, actions: np.ndarray
    ) -> tuple[np.ndarray, dict[str, float], np.ndarray]:
        actions = check_actions(actions, self.num_envs, self.num_robots)
        match = self._step_matching(level)
        positions = self.abstract[level - 1].step(actions)
        reward = self._goal_reward(level, positions, match)
        return reward.astype(np.float32), {"reward/goal": float(reward.mean())}, actions

    def _step_matching(self, level: int) -> np.ndarray | None:
        """(B, N) the top level's matching of robots to goals at the start of a step, which the
        "matched" goal term rewards the step's end by (the assignment the robots observed; the
        matching of the end positions would switch under exploration noise), else None."""
        return self._matching_at(level, self.level_state(level)[0])

    def _matching_at(self, level: int, positions: np.ndarray) -> np.ndarray | None:
        """(B, N) `_step_matching` for level k's robots at `positions`."""
        if level != self.num_levels - 1 or self.task.reward.goal_term != "matched":
            return None
        return rewards.matching(positions, self.goals, self._top_distances(positions))

    def _top_distances(
        self, positions: np.ndarray, goals: np.ndarray | None = None
    ) -> np.ndarray | None:
        """(B, N, M) the top level's robot-goal distances under RewardSpec.goal_distance, or
        None for straight lines (the reward functions' default). `goals`: other goals than
        the env's (B, M, 2)."""
        if not self._geodesic:
            return None
        assert self._paths is not None
        return self._paths(positions) if goals is None else self._paths.to(positions, goals)

    def level_reward(
        self, level: int, start: np.ndarray, end: np.ndarray, targets: np.ndarray
    ) -> np.ndarray:
        """(T, N) float64: the reward of a step of level k's robots from `start` to `end`
        (T, N, 2) against `targets` (T, G_k, 2), any targets, contacts aside (the goal term
        and the target bonus, `_goal_reward`); the "matched" term pairs robots and targets
        at `start`, as a step does (`_step_matching`)."""
        match = None
        if level == self.num_levels - 1 and self.task.reward.goal_term == "matched":
            match = rewards.matching(start, targets, self._top_distances(start, targets))
        return self._goal_reward(level, end, match, targets)

    def _goal_reward(
        self,
        level: int,
        positions: np.ndarray,
        match: np.ndarray | None = None,
        targets: np.ndarray | None = None,
    ) -> np.ndarray:
        """(B, N) what level k's robots at `positions` learn from, contacts aside: the goal term
        of RewardSpec.goal_term / .credit, weighted, plus the target bonus (docs/MODEL.md).
        `match`: the step's matching (`_step_matching`); `targets`: the level's targets
        (default: the env's, `targets(level)`)."""
        spec, top = self.task.reward, level == self.num_levels - 1
        own_targets = targets is None
        targets = self.targets(level) if own_targets else targets
        if top:
            distances = self._top_distances(positions, None if own_targets else targets)
            reward = rewards.top_goal_reward(positions, targets, spec, match, distances)
        else:
            lengths = None
            if self._subgoal_geodesic:
                lengths = self._own_subgoal_lengths(positions, targets)
            reward = rewards.lower_goal_reward(positions, targets, spec, lengths)
        reward = spec.goal_weight * reward
        if rewards.level_bonus(spec, top):
            radius = self.task.success_radius
            reward = reward + rewards.target_bonus(positions, targets, radius, spec, top, match)
        if not top and spec.subgoal_team_share:
            reward = rewards.team_shared(reward, spec.subgoal_team_share)
        return reward

    def _finish(self) -> dict[str, np.ndarray]:
        positions = self.real.positions()
        covered = rewards.covered_goals(positions, self.goals, self.task.success_radius)
        self._needs_reset = True
        return {
            "return": self._totals["return"].copy(),
            "success": covered.all(axis=1).astype(np.float64),
            "coverage": covered.mean(axis=1),
            "collisions": self._totals["collisions"].copy(),
            "obstacle_hits": self._totals["obstacle_hits"].copy(),
            "faults": self._totals["faults"].copy(),
            # max_j min_i d(robot_i, goal_j): success at any radius r is this <= r
            "worst_goal_distance": rewards.goal_distances(positions, self.goals)
            .min(axis=1)
            .max(axis=1),
        }


def make_env(
    task: str | Path | TaskSpec,
    num_envs: int = 1,
    seed: int = 0,
    *,
    flat: bool = False,
    nthread: int = 0,
    path_cache_mb: float | None = None,
) -> HierarchyEnv:
    """The batched HierarchyEnv of a task (name, task file or TaskSpec).

    Args:
        task: a task name in `tasks/`, a path to a task file, or a TaskSpec.
        num_envs: B, environments stepped together.
        seed: seeds the env's Generator (spawns, goals).
        flat: use one level (task.flat()): the real level runs all T steps against the task
            goals, as DDPG and MADDPG do.
        nthread: threads for MuJoCo's batch (0: all CPUs).
        path_cache_mb: cap on the path fields the env caches (`sim.geodesic`; None: none).
    """
    spec = load_task(task)
    if flat:
        spec = spec.flat()
    return HierarchyEnv(
        spec, num_envs=num_envs, seed=seed, nthread=nthread, path_cache_mb=path_cache_mb
    )
