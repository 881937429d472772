"""What counting contacts in every substep costs: the env as shipped (one `Batch.rollout` that
records the contact sensors of all 5 substeps) against the same env sampling the last substep
only (one `Batch.step(nstep=5)`, the sampling before the fix), against raw physics
(`Batch.step(nstep=5)` alone, as `mh-mujoco bench`), in interleaved rounds, best of each.

    python tools/experiments/bench_contacts.py [--task spread_mid] [--envs 64] [--steps 400] [--repeats 5]
    python tools/experiments/bench_contacts.py --nthread 1 --cpu-time --steps 200 --repeats 10

spread_mid, B = 64, random actions. Also prints how many obstacle and robot contacts each
sampling counted over the same steps (the same trajectories: the any-substep env sees more).
`--cpu-time` times the process's CPU seconds instead of wall time, which other jobs on a
shared machine disturb less (with `--nthread 1`, the one thread's work).
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import mujoco.batch
import numpy as np

import mh_mujoco
from mh_mujoco.sim.real import RealLevel, RealStep
from mh_mujoco.sim.robots import check_actions, planar_command, point_mass_controls


class LastSubstepLevel(RealLevel):
    """RealLevel as before the fix: contacts read from the sensors of the last substep."""

    def step(self, actions: np.ndarray) -> RealStep:
        actions = check_actions(actions, self.num_envs, self.num_robots)
        self.ctrl[:, self.scene.ctrl] = point_mass_controls(planar_command(actions), self.mu0)
        faults = np.zeros(self.num_envs, dtype=bool)
        try:
            self.batch.step(nstep=self.substeps)
        except mujoco.batch.SimulationError as error:
            faults[error.ids] = True
        faults |= self.diverged()
        self._count_contacts(self.sensordata[:, None])  # one "substep": the last
        robot, obstacle = self.contacts()
        return RealStep(self.positions(), self.velocities(), robot, obstacle, faults)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="spread_mid")
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--nthread", type=int, default=0, help="batch threads (0: all CPUs)")
    parser.add_argument("--cpu-time", action="store_true", help="time CPU, not wall, seconds")
    args = parser.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter

    def rate(run, steps: int) -> float:
        start = clock()
        run(steps)
        return steps / (clock() - start)

    b = args.envs
    envs = {}
    for name in ("any_substep", "last_substep"):
        env = mh_mujoco.make_env(args.task, num_envs=b, seed=0, flat=True, nthread=args.nthread)
        if env.scene.robot.free_joint:
            raise SystemExit("point-mass tasks only (the last-substep variant skips diff drive)")
        if name == "last_substep":
            real = env.real
            old = LastSubstepLevel(
                real.scene,
                real.arena,
                num_envs=b,
                mu0=real.mu0,
                substeps=real.substeps,
                num_robots=real.num_robots,
                num_goals=real.num_goals,
                nthread=args.nthread,
            )
            env.real = old
        envs[name] = env
    rng = np.random.default_rng(0)
    env0 = envs["any_substep"]
    actions = rng.uniform(size=(64, b, env0.num_robots, env0.action_dim))
    counts = {name: {"obstacle": 0, "robot_pairs": 0} for name in envs}

    def runner(name: str):
        env = envs[name]

        def run(count: int, tally: bool = False) -> None:
            env.reset(seed=0)
            for t in range(count):
                step = env.step(actions[t % 64])
                if tally:
                    robot, obstacle = env.real.contacts()
                    counts[name]["obstacle"] += int(obstacle.sum())
                    counts[name]["robot_pairs"] += int(robot.sum()) // 2
                if step.episode_end:
                    env.reset()

        return run

    batch = mujoco.batch.Batch(env0.scene.model, nsim=b, nthread=args.nthread)
    ctrl = batch.bind("ctrl")
    env0.reset(seed=0)
    start_qpos, start_mocap = env0.real.qpos.copy(), env0.real.mocap_pos.copy()
    forces = np.zeros((64, b, env0.scene.model.nu))
    forces[:, :, env0.scene.ctrl] = point_mass_controls(planar_command(actions), env0.real.mu0)

    def run_raw(count: int) -> None:
        for t in range(count):
            if t % env0.episode_steps == 0:
                batch.reset()
                batch.qpos[:] = start_qpos
                batch.mocap_pos[:] = start_mocap
            ctrl[:] = forces[t % 64]
            batch.step(nstep=env0.task.physics_substeps)

    runs = {name: runner(name) for name in envs} | {"raw_physics": run_raw}
    for name in envs:
        runs[name](args.steps, tally=True)
    best = dict.fromkeys(runs, 0.0)
    for _ in range(args.repeats):
        for name, run in runs.items():
            best[name] = max(best[name], rate(run, args.steps) * b)
    result = {
        "task": args.task,
        "num_envs": b,
        "steps": args.steps,
        "nthread": args.nthread,
        "clock": "cpu" if args.cpu_time else "wall",
        "env_steps_per_s": best,
        "any_over_raw": best["any_substep"] / best["raw_physics"],
        "last_over_raw": best["last_substep"] / best["raw_physics"],
        "any_over_last": best["any_substep"] / best["last_substep"],
        "contacts_counted": counts,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
