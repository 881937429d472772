"""Range sensing (TaskSpec.sensing) and sliding abstract moves (TaskSpec.abstract_moves).

Rays are checked against hand-placed geometry (a box, a cylinder and a convex mesh, a wall)
along several headings, with and without other robots in sight, for both robot kinds; sliding
moves are checked never to put an abstract robot where a real one does not fit.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

import mh_mujoco  # noqa: E402
from mh_mujoco.abstract import AbstractLevel  # noqa: E402
from mh_mujoco.env import SLIDE_CLEARANCE_MARGIN, HierarchyEnv, make_env  # noqa: E402
from mh_mujoco.evaluate import run_episodes  # noqa: E402
from mh_mujoco.policies import RandomPolicy  # noqa: E402
from mh_mujoco.record import RolloutRecorder, read_rollout, write_rollout  # noqa: E402
from mh_mujoco.sim.grid import FreeSpaceGrid, signed_distance  # noqa: E402
from mh_mujoco.task import RangeSensing, TaskError, TaskSpec, load_task  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RANGE = 3.0  # m
PROBE_ARENA = """<mujoco>
  <asset><mesh name="crate" file="{mesh}"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <site name="bounds" type="box" size="2 2 0.01"/>
    <site name="spawn_region" type="box" pos="-1.3 -1.3 0" size="0.5 0.5 0.01"/>
    <site name="goal_region" type="box" pos="1.3 1.3 0" size="0.5 0.5 0.01"/>
    <body name="walls">
      <geom name="wall_south" type="box" pos="0 -2.05 0.15" size="2.1 0.05 0.15"/>
    </body>
    <body name="obstacles">
      <geom name="block" type="box" pos="1 0 0.15" size="0.2 0.2 0.15"/>
      <geom name="post" type="cylinder" pos="0 1 0.15" size="0.15 0.15"/>
      <geom name="crate" type="mesh" mesh="crate" pos="-1 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""
# the crate mesh is an octagonal prism 0.37 m tall whose faces x = +-0.2 and y = +-0.2 span
# |y| <= 0.17 and |x| <= 0.17 (assets/meshes/crate.obj)


@pytest.fixture(scope="module")
def probe_arena(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("rays") / "probe.xml"
    path.write_text(PROBE_ARENA.format(mesh=ROOT / "assets" / "meshes" / "crate.obj"))
    return path


def probe_env(arena: Path, robot: str = "point_mass", see_robots: bool = False) -> HierarchyEnv:
    task = TaskSpec(
        name="rays_probe",
        arena=str(arena),
        robot=robot,
        sensing=RangeSensing(num_rays=8, max_range=RANGE, see_robots=see_robots),
    )
    env = HierarchyEnv(task, num_envs=1, seed=0)
    env.reset(seed=0)
    return env


def place(env: HierarchyEnv, positions, headings=None) -> np.ndarray:
    """Put the robots at `positions` (N, 2) and a goal marker on ray 0 of robot 0; read rays."""
    goals = np.array([[[0.4, 0.0], [1.3, 1.3], [1.6, 1.6]]])  # goal 0 lies across a ray
    heading = None if headings is None else np.asarray(headings, float)[None]
    env.real.reset(np.arange(1), np.asarray(positions, float)[None], goals, heading)
    see = env.task.sensing.see_robots
    return env.rays.read(env.real.positions(), heading, see_robots=see)[0] * RANGE  # metres


DIAGONAL_TO_WALL = 2.0 * np.sqrt(2.0)  # from (0, 0) at -45 or -135 degrees to y = -2
OUT = RANGE  # a ray that meets nothing reads 1: the full range


def test_rays_read_the_distance_to_box_cylinder_mesh_and_wall(probe_arena: Path) -> None:
    env = probe_env(probe_arena)
    metres = place(env, [[0.0, 0.0], [1.6, -1.0], [-1.0, 0.8]])
    # robot 0 at the origin, rays every 45 degrees from +x: the box's face at x = 0.8 (the
    # goal marker at x = 0.4 is not seen), nothing, the cylinder at y = 0.85, nothing, the
    # mesh's face at x = -0.8, the wall (y = -2) diagonally, straight down, diagonally
    expected = [0.8, OUT, 0.85, OUT, 0.8, DIAGONAL_TO_WALL, 2.0, DIAGONAL_TO_WALL]
    np.testing.assert_allclose(metres[0], expected, atol=1e-6)
    # robot 2 above the mesh: straight down it meets the mesh's top face y = 0.2 from y = 0.8
    np.testing.assert_allclose(metres[2, 6], 0.6, atol=1e-6)
    # robot 1: the wall 1 m below it; nothing up or to the right
    np.testing.assert_allclose(metres[1, [0, 2, 6]], [OUT, OUT, 1.0], atol=1e-6)


def test_rays_see_other_robots_only_when_asked(probe_arena: Path) -> None:
    positions = [[0.0, 0.0], [0.45, 0.0], [-1.5, 1.5]]
    blind = place(probe_env(probe_arena), positions)
    seeing = place(probe_env(probe_arena, see_robots=True), positions)
    # robot 0 looks at robot 1's disc (radius 0.1) 0.35 m away; without see_robots at the box
    np.testing.assert_allclose([blind[0, 0], seeing[0, 0]], [0.8, 0.35], atol=1e-6)
    # robot 1 looks back at robot 0 (its own disc is never seen); blind, it sees the mesh
    np.testing.assert_allclose([blind[1, 4], seeing[1, 4]], [1.25, 0.35], atol=1e-6)
    np.testing.assert_allclose([blind[1, 0], seeing[1, 0]], [0.35, 0.35], atol=1e-6)


@pytest.mark.parametrize("heading_deg", [90.0, -45.0])
def test_diff_drive_rays_turn_with_the_robot(probe_arena: Path, heading_deg: float) -> None:
    env = probe_env(probe_arena, robot="diff_drive")
    heading = np.deg2rad(heading_deg)
    metres = place(env, [[0.0, 0.0], [1.6, -1.0], [-1.5, 1.5]], headings=[heading, 0.0, 0.0])
    world = [0.8, OUT, 0.85, OUT, 0.8, DIAGONAL_TO_WALL, 2.0, DIAGONAL_TO_WALL]  # by world angle
    shift = int(round(heading_deg / 45.0))
    expected = [world[(j + shift) % 8] for j in range(8)]  # ray j points at heading + 45 j
    np.testing.assert_allclose(metres[0], expected, atol=2e-3)  # the chassis settles a little


def test_observation_ends_with_the_readings_and_bounds_hold() -> None:
    env = make_env("spread_high_sensing", num_envs=4, seed=0, flat=True)
    assert env.obs_dim(0) == 4 + 2 * 3 + 2 * 2 + 8
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    low, high = env.obs_bounds(0)
    seen_short = False
    for _ in range(env.episode_steps):
        step = env.step(rng.uniform(0, 1, (4, 3, 5)))
        fresh = env.rays.read(env.real.positions())
        np.testing.assert_allclose(step.next_obs[..., -8:], fresh, atol=1e-6)
        assert np.all(step.next_obs >= low) and np.all(step.next_obs <= high)
        seen_short |= bool((fresh < 1).any())
    assert seen_short  # the walls and obstacles of the high arena are in reach


def test_paper_tasks_have_no_rays_and_bad_sensing_is_refused() -> None:
    for name in ("spread_low", "spread_mid", "spread_high", "warehouse"):
        env = make_env(name, num_envs=1, seed=0)
        assert env.rays is None and not env.sensing_levels
        assert [env.obs_dim(k) for k in range(2)] == [14, 14]
        assert env.task.abstract_moves == "free"
    task = load_task("spread_mid")
    with pytest.raises(TaskError, match="num_rays must be an integer >= 0"):
        RangeSensing(num_rays=-1)
    with pytest.raises(TaskError, match="max_range must be a finite number > 0"):
        RangeSensing(num_rays=4, max_range=0.0)
    with pytest.raises(TaskError, match=r"sensing levels \[2\] do not exist"):
        dataclasses.replace(task, sensing=RangeSensing(num_rays=4, levels=(0, 2)))
    with pytest.raises(TaskError, match="unknown abstract_moves 'walk'; valid: free, slide"):
        dataclasses.replace(task, abstract_moves="walk")
    # a task round-trips through its config dict (run dirs), and the flat task keeps level 0
    sensing = load_task("spread_mid_sensing")
    assert TaskSpec.from_dict(sensing.to_dict()) == sensing
    assert sensing.flat().sensing.levels == (0,)


def test_a_slide_follows_a_wall_and_stops_at_it() -> None:
    # free space: x < 0.5 (a wall's clearance zone beyond), bounds [-2, 2]^2
    resolution = 0.05
    xs = -2 + resolution / 2 + resolution * np.arange(80)
    free = np.broadcast_to(xs[None, :] < 0.5, (80, 80)).copy()
    grid = FreeSpaceGrid(
        origin=np.array([xs[0], xs[0]]), resolution=resolution, free=free, clearance=0.1
    )
    level = AbstractLevel(
        num_envs=2, num_robots=1, bounds=np.array([[-2, -2], [2, 2]]), sensitivity_ratio=1.0,
        top_speed=10.0, dt=0.1, free_space=grid,
    )  # fmt: skip
    level.reset(np.arange(2), np.zeros((2, 1, 2)))
    up_right = np.array([0, 0, 1, 0, 1.0])  # (no-op, left, right, down, up)
    right = np.array([0, 0, 1, 0, 0.0])
    end = level.step(np.stack([up_right, right])[:, None])[:, 0]  # 1 m per axis at full command
    assert 0.5 - 2 * resolution < end[0, 0] < 0.5 and end[0, 1] == pytest.approx(1.0)
    assert 0.5 - 2 * resolution < end[1, 0] < 0.5 and end[1, 1] == pytest.approx(0.0)
    assert grid.is_free(end).all()


@pytest.mark.parametrize("task", ["spread_high_sensing", "warehouse_sensing"])
def test_no_abstract_robot_ever_stands_in_an_obstacle(task: str) -> None:
    """Random actions, 16 envs x 12 episodes: every abstract position (and so every subgoal)
    keeps the robot radius from every obstacle and wall footprint, up to the grid's cell
    half-diagonal; the paper's free moves do not (the check can fail)."""
    outcomes = {}
    for moves in ("slide", "free"):
        spec = dataclasses.replace(load_task(task), abstract_moves=moves)
        env = HierarchyEnv(spec, num_envs=16, seed=1)
        footprints = env.arena.obstacle_footprints + env.arena.wall_footprints
        rng = np.random.default_rng(2)
        positions = []
        for episode in range(12):
            env.reset(seed=episode)
            done = False
            while not done:
                level = env.acting_level
                done = env.step(rng.uniform(0, 1, (16, 3, 5))).episode_end
                if level == 1:
                    positions.append(env.abstract[0].positions.reshape(-1, 2).copy())
        points = np.concatenate(positions)
        gaps = np.min([signed_distance(points, polygon) for polygon in footprints], axis=0)
        moved = np.linalg.norm(np.diff(np.stack(positions), axis=0), axis=-1).mean()
        outcomes[moves] = (gaps.min(), moved)
    radius = 0.1
    half_cell = 0.05 * np.sqrt(2) / 2
    slide_gap, slide_moved = outcomes["slide"]
    free_gap, free_moved = outcomes["free"]
    assert slide_gap >= radius + SLIDE_CLEARANCE_MARGIN - half_cell
    assert free_gap < 0  # free abstract robots do enter obstacles
    assert slide_moved > 0.5 * free_moved  # and sliding robots still get about


def test_rollout_keeps_the_rays(tmp_path: Path) -> None:
    env = make_env("spread_mid_sensing", num_envs=2, seed=0)
    recorder = RolloutRecorder(env, episodes=2)
    run_episodes(
        env, recorder.wrap(RandomPolicy(np.random.default_rng(0))), 2, 5, on_step=recorder.on_step
    )
    rollout = recorder.rollout(policy="random", seed=5)
    path = write_rollout(tmp_path / "rays.rollout.npz", rollout)
    back = read_rollout(path)
    assert back.header["rays"] == {
        "num_rays": 8, "max_range": 1.0, "height": 0.06, "see_robots": False,
    }  # fmt: skip
    for name in ("rays", "ray_ends"):
        np.testing.assert_array_equal(back.arrays[name], rollout.arrays[name].astype(np.float32))
    assert back.arrays["rays"].shape == (2, 41, 3, 8)
    # each ray ends max_range * reading away from its robot, along its angle
    reach = np.linalg.norm(
        back.arrays["ray_ends"] - back.arrays["robot_xy"][:, :, :, None], axis=-1
    )
    np.testing.assert_allclose(reach, back.arrays["rays"] * 1.0, atol=1e-5)
    assert (back.arrays["rays"] < 1).any() and (back.arrays["rays"] == 1).any()
    # a task without rays writes none
    plain = make_env("spread_mid", num_envs=1, seed=0)
    recorder = RolloutRecorder(plain, episodes=1)
    run_episodes(
        plain, recorder.wrap(RandomPolicy(np.random.default_rng(0))), 1, 5, on_step=recorder.on_step
    )
    back = read_rollout(
        write_rollout(tmp_path / "plain.rollout.npz", recorder.rollout(policy="random", seed=5))
    )
    assert "rays" not in back.arrays and "rays" not in back.header


def test_pettingzoo_api_with_rays() -> None:
    from pettingzoo.test import parallel_api_test

    env = mh_mujoco.parallel_env("spread_mid_sensing")
    assert env.observation_space("robot_0").shape == (4 + 6 + 4 + 8,)
    parallel_api_test(env, num_cycles=45)


def test_viewer_draws_the_rays_of_the_shown_step(tmp_path: Path) -> None:
    import viser

    from mh_mujoco.viewer.scene import RolloutScene, layer_names

    env = make_env("spread_high_sensing", num_envs=1, seed=0)
    recorder = RolloutRecorder(env, episodes=1)
    run_episodes(
        env, recorder.wrap(RandomPolicy(np.random.default_rng(1))), 1, 2, on_step=recorder.on_step
    )
    rollout = read_rollout(
        write_rollout(tmp_path / "r.rollout.npz", recorder.rollout(policy="random", seed=2))
    )
    assert layer_names(rollout)[-1] == "rays"
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = RolloutScene(server.scene, rollout)
        for frame in (0, 17, 40):
            scene.show(0, frame)
            drawn = scene.ray_points()  # (N R, 2, 3): one frame's rays, nothing else
            ends = rollout.arrays["ray_ends"][0, frame].reshape(-1, 2)
            starts = np.repeat(rollout.arrays["robot_xy"][0, frame], 8, axis=0)
            np.testing.assert_allclose(drawn[:, 0, :2], starts, atol=1e-5)
            np.testing.assert_allclose(drawn[:, 1, :2], ends, atol=1e-5)
    finally:
        server.stop()


def points_of_offsets(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(B, N, P, 2) the points that (B, N, 2 P) Cartesian offsets from `positions` (B, N, 2)
    point at."""
    return positions[:, :, None] + offsets.reshape(offsets.shape[:2] + (-1, 2))


def same_points(found: np.ndarray, expected: np.ndarray) -> None:
    """Each robot's points (B, N, P, 2) are `expected` (B, N, P, 2) in some order."""

    def keys(points: np.ndarray) -> np.ndarray:  # sorted by x (then y): order-free
        return np.sort(points[..., 0] * 1e3 + points[..., 1], axis=-1)

    assert found.shape == expected.shape
    np.testing.assert_allclose(keys(found), keys(expected), atol=1e-3)


@pytest.mark.parametrize("built_by", ["make_learner", "trainer"])
def test_learners_take_the_rays_as_they_are(built_by) -> None:
    """With cartesian inputs (the strong profile) the polar pairs get (dx, dy) and the range
    readings pass through unchanged, at every level's own width, whether the learner is made
    directly or by a training run: each robot's position plus its first offsets is where its
    targets are (the level's subgoals, or the task goals at the top), plus the rest is where
    the other robots are; none of the offsets comes from a range reading."""
    import torch

    from mh_mujoco.learn.mhddpg import make_learner
    from mh_mujoco.learn.nets import cartesian_dim
    from mh_mujoco.learn.profiles import PROFILES
    from mh_mujoco.learn.run import Run

    task = load_task("spread_high_matched_rays")  # rays at level 0 only
    if built_by == "trainer":
        run = Run(task, "mhddpg", PROFILES["strong"], seed=0, num_envs=4)
        env, learner = run.env, run.learner
    else:
        env = make_env(task, num_envs=4, seed=0)
        learner = make_learner(
            "mhddpg", num_agents=3, obs_dims=[env.obs_dim(k) for k in range(2)],
            profile=PROFILES["strong"], generator=torch.Generator().manual_seed(0),
            rays=[env.ray_count(k) for k in range(2)],
        )  # fmt: skip
    env.reset(seed=0)
    dims = [env.obs_dim(k) for k in range(2)]
    rays = [env.ray_count(k) for k in range(2)]
    assert dims == [22, 14] and rays == [8, 0]
    num_targets = [3, 3]  # each robot's subgoals at level 0 (one per robot), the 3 goals above
    for level in (1, 0):
        obs = env.observe(level)
        inputs = learner.inputs(torch.from_numpy(obs), level).numpy()
        assert inputs.shape[-1] == cartesian_dim(dims[level], rays[level]) == dims[level] + 10
        np.testing.assert_array_equal(inputs[..., : dims[level]], obs)  # rays as they are
        positions = env.level_state(level)[0]  # (B, N, 2)
        points = points_of_offsets(positions, inputs[..., dims[level] :])  # (B, N, 5, 2)
        targets = np.broadcast_to(env.targets(level)[:, None], (4, 3, 3, 2))
        same_points(points[:, :, : num_targets[level]], targets)
        others = np.stack([np.delete(positions, i, axis=1) for i in range(3)], axis=1)
        same_points(points[:, :, num_targets[level] :], others)
        assert learner.act(level, obs, explore=False, generator=None).shape == (4, 3, 5)
        env.step(np.full((4, 3, 5), 0.2))
    learner.close()
