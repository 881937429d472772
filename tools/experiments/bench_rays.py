"""Range sensing: one `Batch.ray` call per step against MuJoCo `rangefinder` sensors.

    python tools/experiments/bench_rays.py [--num-envs 64] [--rays 8] [--steps 200]

Both read R horizontal rays per robot in spread_mid's scene (3 point masses, B envs).
`Batch.ray` casts them once per real step, after the physics; rangefinder sensors (sites on
each robot, one sensor per ray) are evaluated by MuJoCo at every physics substep inside the
batched rollout, since sensors cannot be asked for at one substep only. Prints milliseconds
per real step (B envs) of: the physics alone, physics + Batch.ray, physics with rangefinders,
interleaved, best of 5 (a load change on the shared machine hits all alike).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402
import mujoco.batch  # noqa: E402

import mh_mujoco  # noqa: E402,F401  (sets MUJOCO_GL)
from mh_mujoco.env import make_env  # noqa: E402
from mh_mujoco.sim.rays import SENSOR_HEIGHT, RaySensor, ray_angles  # noqa: E402
from mh_mujoco.sim.robots import robot_model  # noqa: E402
from mh_mujoco.sim.scene import compile_scene, compose_mjcf  # noqa: E402


def rangefinder_model(env, num_rays: int, max_range: float) -> mujoco.MjModel:
    """spread_mid's scene with `num_rays` rangefinder sensors on every robot."""
    task = env.task
    root = compose_mjcf(
        env.arena,
        robot_model(task.robot),
        task.num_robots,
        task.num_goals,
        timestep=task.control_dt / task.physics_substeps,
    )
    for i in range(task.num_robots):
        base = root.find("body", f"robot{i}/base")
        for j, angle in enumerate(ray_angles(num_rays)):
            site = base.add(
                "site", name=f"ray{j}", pos=[0, 0, 0], zaxis=[np.cos(angle), np.sin(angle), 0]
            )
            root.sensor.add("rangefinder", name=f"range_{i}_{j}", site=site, cutoff=max_range)
    model, _, _ = compile_scene(root)
    return model


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--rays", type=int, default=8)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    b, r = args.num_envs, args.rays
    env = make_env("spread_mid", num_envs=b, seed=0, flat=True)
    env.reset(seed=0)
    substeps = env.task.physics_substeps
    plain = mujoco.batch.Batch(env.scene.model, nsim=b)
    sensed = mujoco.batch.Batch(rangefinder_model(env, r, 1.0), nsim=b)
    for batch in (plain, sensed):
        batch.qpos[:] = env.real.qpos[:, : batch.qpos.shape[1]]
    sensor = RaySensor(
        plain, num_rays=r, max_range=1.0, height=SENSOR_HEIGHT["point_mass"],
        robot_bodies=env.scene.robot_body,
    )  # fmt: skip
    xy = env.scene.qpos_xy
    records = {
        "plain": {"sensordata": np.zeros((b, substeps, plain.get_model(0).nsensordata))},
        "sensed": {"sensordata": np.zeros((b, substeps, sensed.get_model(0).nsensordata))},
    }

    def physics(count: int) -> None:
        for _ in range(count):
            plain.rollout(substeps, record=("sensordata",), out=records["plain"])

    def physics_and_ray(count: int) -> None:
        for _ in range(count):
            plain.rollout(substeps, record=("sensordata",), out=records["plain"])
            sensor.read(plain.qpos[:, xy])

    def rangefinders(count: int) -> None:
        for _ in range(count):
            sensed.rollout(substeps, record=("sensordata",), out=records["sensed"])

    runs = {
        "physics": physics,
        "physics_batch_ray": physics_and_ray,
        "physics_rangefinder": rangefinders,
    }
    best = dict.fromkeys(runs, float("inf"))
    for run in runs.values():
        run(5)  # warm up
    for _ in range(5):
        for name, run in runs.items():
            start = time.perf_counter()
            run(args.steps)
            best[name] = min(best[name], (time.perf_counter() - start) / args.steps)
    result = {"num_envs": b, "rays_per_robot": r, "robots": env.num_robots}
    result.update({f"{name}_ms_per_step": 1e3 * t for name, t in best.items()})
    result["batch_ray_over_physics"] = best["physics_batch_ray"] / best["physics"]
    result["rangefinder_over_physics"] = best["physics_rangefinder"] / best["physics"]
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
