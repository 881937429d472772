"""`mh-mujoco bench`: the env's speed against raw `mujoco.batch` and PettingZoo's mpe2, measured
side by side in one run (ratios are what to compare on a shared, noisy machine), and the
learners' (`learn.bench`): `train_over_env` is MH-DDPG's training speed (`paper` profile) over
the env's `real_env_steps_per_s` in the same run (the mean of the env measured before and after
the training runs), `train_over_env_<algo>_<profile>[_1_thread]` the same for each training
figure."""

from __future__ import annotations

import os
import platform
import time

import mujoco
import mujoco.batch
import numpy as np

from mh_mujoco.env import make_env

BENCH_TASK = "spread_mid"
RAYS_TASK = "spread_mid_sensing"  # BENCH_TASK with 8 rays per robot (and sliding abstract moves)


def _rate(run, steps: int, repeats: int) -> float:
    """Best of `repeats` timings of run(steps), in calls per second."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run(steps)
        best = min(best, time.perf_counter() - start)
    return steps / best


def bench_real_env(
    num_envs: int, steps: int, repeats: int, nthread: int
) -> tuple[float, float, float]:
    """(real_env_steps_per_s, raw_physics_env_steps_per_s, rays_env_steps_per_s) for the flat
    BENCH_TASK env, the same physics raw, and the flat RAYS_TASK env (8 rays per robot)."""
    env = make_env(BENCH_TASK, num_envs=num_envs, seed=0, flat=True, nthread=nthread)
    rays_env = make_env(RAYS_TASK, num_envs=num_envs, seed=0, flat=True, nthread=nthread)
    rng = np.random.default_rng(0)
    actions = rng.uniform(size=(64, num_envs, env.num_robots, env.action_dim))

    def stepper(env):
        def run(count: int) -> None:
            env.reset(seed=0)
            for t in range(count):
                if env.step(actions[t % 64]).episode_end:
                    env.reset()

        return run

    run_env, run_rays = stepper(env), stepper(rays_env)

    batch = mujoco.batch.Batch(env.scene.model, nsim=num_envs, nthread=nthread)
    ctrl = batch.bind("ctrl")
    mu0 = env.task.levels[0].sensitivity
    u = np.stack((actions[..., 2] - actions[..., 1], actions[..., 4] - actions[..., 3]), axis=-1)
    forces = np.zeros((64, num_envs, env.scene.model.nu))
    forces[:, :, env.scene.ctrl] = mu0 * u  # the same controls the env writes
    substeps = env.task.physics_substeps

    env.reset(seed=0)
    start_qpos, start_mocap = env.real.qpos.copy(), env.real.mocap_pos.copy()

    def run_raw(count: int) -> None:  # from the env's spawn state, reset as often as the env
        for t in range(count):
            if t % env.episode_steps == 0:
                batch.reset()
                batch.qpos[:] = start_qpos
                batch.mocap_pos[:] = start_mocap
            ctrl[:] = forces[t % 64]
            batch.step(nstep=substeps)

    run_env(10), run_raw(10), run_rays(10)  # warm up
    # interleaved, best of each: a load change on the shared machine hits all alike
    env_rate = raw_rate = rays_rate = 0.0
    for _ in range(repeats):
        env_rate = max(env_rate, _rate(run_env, steps, 1))
        raw_rate = max(raw_rate, _rate(run_raw, steps, 1))
        rays_rate = max(rays_rate, _rate(run_rays, steps, 1))
    return env_rate * num_envs, raw_rate * num_envs, rays_rate * num_envs


def mpe2_spread_module():
    """mpe2's simple_spread module (v4 since mpe2 1.2, v3 before), or None without mpe2."""
    import importlib

    for name in ("mpe2.simple_spread_v4", "mpe2.simple_spread_v3"):
        try:
            return importlib.import_module(name)
        except ImportError:
            continue
    return None


def bench_mpe2(steps: int, repeats: int) -> float | None:
    """Env steps per second of mpe2's simple_spread (3 agents, continuous actions), or None."""
    module = mpe2_spread_module()
    if module is None:
        return None
    env = module.parallel_env(N=3, max_cycles=25, continuous_actions=True)
    rng = np.random.default_rng(0)
    space = env.action_space(env.possible_agents[0])
    actions = rng.uniform(0, 1, size=(64, len(env.possible_agents)) + space.shape).astype(
        np.float32
    )
    env.reset(seed=0)

    def run(count: int) -> None:
        env.reset(seed=0)
        for t in range(count):
            if not env.agents:
                env.reset()
            env.step({agent: actions[t % 64, i] for i, agent in enumerate(env.agents)})

    run(10)
    return _rate(run, steps, repeats)


def run_bench(quick: bool = False, num_envs: int = 64, nthread: int = 0) -> dict:
    """All figures of `bench --json` (learner figures when the learners are installed)."""
    steps, repeats = (40, 1) if quick else (400, 5)
    real, raw, rays = bench_real_env(num_envs, steps, repeats, nthread)
    mpe = bench_mpe2(steps * 4, repeats)
    result: dict = {
        "task": BENCH_TASK,
        "num_envs": num_envs,
        "nthread": nthread or os.cpu_count(),
        "machine": f"{platform.machine()} {platform.processor() or ''} {os.cpu_count()} cpus".strip(),
        "mujoco_version": mujoco.__version__,
        "real_env_steps_per_s": real,
        "raw_physics_env_steps_per_s": raw,
        "real_over_raw": real / raw,
        "rays_task": RAYS_TASK,
        "rays_env_steps_per_s": rays,
        "rays_over_raw": rays / raw,
        "mpe2_env_steps_per_s": mpe,
        "mpe2_env": getattr(mpe2_spread_module(), "__name__", None),
        "real_over_mpe2": None if mpe is None else real / mpe,
    }
    try:
        from mh_mujoco.learn.bench import bench_learners
    except ImportError:
        return result
    result.update(bench_learners(quick=quick))
    # the env again after the training runs: their ratio to the env uses the mean of both
    real_after = bench_real_env(num_envs, steps, repeats, nthread)[0]
    env_rate = (real + real_after) / 2
    result["real_env_steps_per_s_after_training"] = real_after
    result["train_over_env"] = result["train_env_steps_per_s"] / env_rate
    for key in [k for k in result if k.startswith("train_env_steps_per_s_")]:
        result["train_over_env" + key.removeprefix("train_env_steps_per_s")] = (
            result[key] / env_rate
        )
    return result
