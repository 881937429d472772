"""The algorithm zoo's figures: BenchMARL on mh_mujoco, batched env against the PettingZoo path.

    python tools/experiments/bench_zoo.py envs --json    # env steps/s of each door, random actions
    python tools/experiments/bench_zoo.py speed --json   # a BenchMARL MAPPO run on each backend
    python tools/experiments/bench_zoo.py train --minutes 12 \
        --out docs/results/benchmarl_mappo_spread_low.json

`speed` runs the same BenchMARL MAPPO experiment (same config, same seed) on the task's
`batched` backend (mh_mujoco.torchrl_env, B envs in one call) and on its `pettingzoo` backend
(B PettingZoo adapters in TorchRL's SerialEnv, what BenchMARL does with a PettingZoo env) and
reports env steps/s = frames / BenchMARL's own timers: iteration time (collection +
training) and collection time alone. `train` trains MAPPO on the batched backend for a frame budget, then evaluates
the deterministic policy on the project's evaluation episodes (tools/reproduce.py: seed 100000,
200 episodes, success = every goal within 0.1 m at the episode's end).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from mh_mujoco.evaluate import EVAL_SEED  # noqa: E402  (tools/reproduce.py's evaluation seed)

EVAL_EPISODES = 200


def experiment_config(args: argparse.Namespace, save_folder: str):
    """BenchMARL's default experiment config with this run's budget (csv timers, no eval)."""
    from benchmarl.experiment import ExperimentConfig

    config = ExperimentConfig.get_from_yaml()
    config.loggers, config.create_json, config.evaluation, config.render = (
        ["csv"],
        False,
        False,
        False,
    )
    config.save_folder = save_folder
    config.max_n_frames = args.iters * args.frames_per_batch
    config.on_policy_collected_frames_per_batch = args.frames_per_batch
    config.on_policy_n_envs_per_worker = args.num_envs
    config.on_policy_n_minibatch_iters = args.minibatch_iters
    config.on_policy_minibatch_size = args.minibatch_size
    if getattr(args, "lr", None) is not None:
        config.lr = args.lr
    return config


def run_mappo(args: argparse.Namespace, backend: str):
    """(experiment, timers) of a BenchMARL MAPPO run of `args.task` on `backend`; timers are
    BenchMARL's own per-iteration seconds: {"collection": [...], "iteration": [...]}."""
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment
    from benchmarl.models.mlp import MlpConfig

    from mh_mujoco.benchmarl import MhMujocoTask

    task = MhMujocoTask[args.task.upper()].get_task()
    task.config["backend"] = backend
    mlp = MlpConfig.get_from_yaml()
    mlp.num_cells = [int(width) for width in args.cells.split(",")]
    with tempfile.TemporaryDirectory() as folder:
        experiment = Experiment(
            task=task,
            algorithm_config=MappoConfig.get_from_yaml(),
            model_config=mlp,
            critic_model_config=mlp,
            seed=args.seed,
            config=experiment_config(args, folder),
        )
        experiment.run()
        timers = {}
        for name in ("collection", "iteration"):
            path = next(Path(folder).rglob(f"timers_{name}_time.csv"))
            rows = [line.split(",") for line in path.read_text().split()]
            timers[name] = [float(row[1]) for row in rows]
    return experiment, timers


def cmd_speed(args: argparse.Namespace) -> dict:
    import torch

    torch.set_num_threads(args.torch_threads)
    figures: dict = {
        "task": args.task,
        "algorithm": "mappo",
        "num_envs": args.num_envs,
        "frames_per_batch": args.frames_per_batch,
        "iters": args.iters,
        "minibatch_iters": args.minibatch_iters,
        "minibatch_size": args.minibatch_size,
        "torch_threads": args.torch_threads,
        "cells": args.cells,
    }
    for backend in args.backends.split(","):
        experiment, timers = run_mappo(args, backend)
        frames = experiment.total_frames
        collection, total = sum(timers["collection"]), sum(timers["iteration"])
        figures[f"{backend}_collection_env_steps_per_s"] = frames / collection
        figures[f"{backend}_env_steps_per_s"] = frames / total
        print(
            f"{backend:10s} {frames} frames: collection {collection:.1f} s, iterations "
            f"{total:.1f} s: {frames / total:,.0f} env steps/s",
            file=sys.stderr,
        )
    for kind, name in (("collection_env_steps_per_s", "collection"), ("env_steps_per_s", "run")):
        if f"batched_{kind}" in figures and f"pettingzoo_{kind}" in figures:
            ratio = figures[f"batched_{kind}"] / figures[f"pettingzoo_{kind}"]
            figures[f"speedup_{name}"] = ratio
    return figures


def cmd_envs(args: argparse.Namespace) -> dict:
    """Env steps/s of each door with random actions (no learner): PettingZoo raw, through
    TorchRL's PettingZooWrapper, as a SerialEnv of B, and the batched TorchRL env."""
    from torchrl.envs import SerialEnv
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    import mh_mujoco

    rng = np.random.default_rng(0)
    figures: dict = {"task": args.task, "num_envs": args.num_envs}
    env = mh_mujoco.parallel_env(args.task, seed=0)
    env.reset(seed=0)
    start, steps = time.perf_counter(), 0
    while time.perf_counter() - start < args.seconds:
        if not env.agents:
            env.reset()
        env.step({agent: rng.uniform(0, 1, 5) for agent in env.agents})
        steps += 1
    figures["pettingzoo_raw_env_steps_per_s"] = steps / (time.perf_counter() - start)

    def wrapped():
        zoo = mh_mujoco.parallel_env(args.task, seed=0)
        return PettingZooWrapper(zoo, group_map={"agents": zoo.possible_agents}, return_state=True)

    for name, torch_env, width in (
        ("pettingzoo_torchrl", wrapped(), 1),
        ("pettingzoo_serial", SerialEnv(args.num_envs, wrapped), args.num_envs),
        ("batched_torchrl", mh_mujoco.torchrl_env(args.task, args.num_envs, seed=0), args.num_envs),
    ):
        td = torch_env.reset()
        start, calls = time.perf_counter(), 0
        while time.perf_counter() - start < args.seconds:
            td = torch_env.rand_action(td)
            _, td = torch_env.step_and_maybe_reset(td)
            calls += 1
        figures[f"{name}_env_steps_per_s"] = calls * width / (time.perf_counter() - start)
        torch_env.close()
    return figures


class BenchmarlPolicy:
    """A BenchMARL policy as a project policy (reset(env), act(env)), acting deterministically."""

    def __init__(self, policy):
        self.policy = policy

    def reset(self, env) -> None:
        pass

    def act(self, env) -> np.ndarray:
        import torch
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        obs = torch.from_numpy(env.observe(0))
        b, n = obs.shape[:2]
        td = TensorDict({"agents": TensorDict({"observation": obs}, [b, n])}, [b])
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return self.policy(td).get(("agents", "action")).numpy()


def cmd_train(args: argparse.Namespace) -> dict:
    import torch

    import mh_mujoco
    from mh_mujoco.evaluate import run_episodes, summarise

    torch.set_num_threads(args.torch_threads)
    if args.minutes is not None:  # frames that fit the budget, from a one-iteration probe
        probe = argparse.Namespace(**{**vars(args), "iters": 1})
        _, timers = run_mappo(probe, "batched")
        per_iter = timers["iteration"][0]
        args.iters = max(1, int(args.minutes * 60 / per_iter))
        print(f"one iteration {per_iter:.1f} s: {args.iters} iterations", file=sys.stderr)
    start = time.perf_counter()
    experiment, _ = run_mappo(args, "batched")
    wall = time.perf_counter() - start
    env = mh_mujoco.make_env(args.task, num_envs=64, seed=EVAL_SEED, flat=True)
    summary = summarise(
        run_episodes(env, BenchmarlPolicy(experiment.policy), EVAL_EPISODES, EVAL_SEED)
    )
    import benchmarl

    result = {
        "task": args.task,
        "algorithm": "benchmarl mappo",
        "benchmarl_version": benchmarl.__version__,
        "seed": args.seed,
        "env_steps": experiment.total_frames,
        "train_episodes": experiment.total_frames // env.episode_steps,
        "train_wall_s": wall,
        "num_envs": args.num_envs,
        "frames_per_batch": args.frames_per_batch,
        "minibatch_iters": args.minibatch_iters,
        "minibatch_size": args.minibatch_size,
        "cells": args.cells,
        "lr": experiment.config.lr,
        "eval_seed": EVAL_SEED,
        **summary,
    }
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("envs", "speed", "train"))
    parser.add_argument("--task", default="spread_low", help="an mh_mujoco task name")
    parser.add_argument("--num-envs", type=int, default=60, help="B: envs per collector")
    parser.add_argument("--frames-per-batch", type=int, default=6000, help="frames per iteration")
    parser.add_argument("--iters", type=int, default=2, help="iterations (speed, train)")
    parser.add_argument(
        "--minibatch-iters", type=int, default=45, help="MAPPO epochs per batch (BenchMARL: 45)"
    )
    parser.add_argument(
        "--minibatch-size", type=int, default=400, help="MAPPO minibatch (BenchMARL: 400)"
    )
    parser.add_argument(
        "--cells", default="256,256", help="actor and critic MLP widths (BenchMARL: 256,256)"
    )
    parser.add_argument("--lr", type=float, default=None, help="learning rate (BenchMARL: 5e-5)")
    parser.add_argument("--backends", default="batched,pettingzoo", help="speed: which to run")
    parser.add_argument("--minutes", type=float, default=None, help="train: wall budget")
    parser.add_argument("--seconds", type=float, default=5.0, help="envs: seconds per door")
    parser.add_argument("--seed", type=int, default=0, help="experiment seed")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--out", default=None, help="train: write the result JSON here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    if args.num_envs < 1 or args.frames_per_batch < args.num_envs or args.iters < 1:
        parser.error("need --num-envs >= 1, --frames-per-batch >= --num-envs, --iters >= 1")
    command = {"envs": cmd_envs, "speed": cmd_speed, "train": cmd_train}[args.command]
    if args.json:  # stdout holds the JSON alone: the libraries' logs go to stderr meanwhile
        sys.stdout.flush()
        stdout = os.dup(1)
        os.dup2(2, 1)
        try:
            result = command(args)
        finally:
            sys.stdout.flush()
            os.dup2(stdout, 1)
            os.close(stdout)
        print(json.dumps(result))
    else:
        result = command(args)
        for key, value in result.items():
            print(f"{key:>32}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
