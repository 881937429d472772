"""Does `torch.compile` of the update pay on this CPU? The MADDPG group update
(`maddpg.update_group`, 3 agents, the `paper` networks with Cartesian inputs, minibatch 1024,
one torch thread) eager against compiled (inductor, its C++ kernels; the fused Adam step and the
scalar reads stay eager, as graph breaks), timed in alternating chunks, median of each.

    python tools/experiments/bench_compile.py [--profile paper] [--chunks 6] [--seconds 0.5]
    python tools/experiments/bench_compile.py --profile strong --seeds 3 [--precision bfloat16]

Prints the compile time (the first calls) and both rates. The compiled group and the eager one
start from the same weights and see the same minibatch. With `--seeds S` it times the
seed-stacked update instead (`maddpg.update_seeds`, S seeds of 3 agents, a shared centralised
group of top-level width, the profile's own minibatch): there the TD3 delay's branch sits
outside `_critic_step` and `_actor_step`, which are compiled (their optimiser steps left eager),
and the rest of the round stays eager.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import numpy as np
import torch

import mh_mujoco.learn.maddpg as maddpg
import mh_mujoco.learn.nets as nets
from mh_mujoco.learn.maddpg import ActorCriticGroup, update_group
from mh_mujoco.learn.profiles import PROFILES

OBS_DIM = nets.cartesian_dim(14)


def _setup(profile):
    g = torch.Generator().manual_seed(0)
    group = ActorCriticGroup(
        num_agents=3, obs_dim=OBS_DIM, profile=profile, centralised=True, generator=g
    )
    size = profile.batch_size
    batch = {
        "obs": torch.randn(size, 3, OBS_DIM, generator=g),
        "action": torch.softmax(torch.randn(size, 3, 5, generator=g), -1),
        "reward": torch.randn(size, 3, generator=g),
        "next_obs": torch.randn(size, 3, OBS_DIM, generator=g),
    }
    return group, batch


TOP_OBS_DIM = 40  # the high configuration's top level with Cartesian inputs, about


def _seed_setup(profile, seeds: int):
    group = ActorCriticGroup(
        num_agents=3,
        obs_dim=TOP_OBS_DIM,
        profile=profile,
        centralised=True,
        generator=torch.Generator().manual_seed(0),
        seeds=seeds,
    )
    g = torch.Generator().manual_seed(1)
    shape = (seeds, profile.batch_size, 3)
    batch = {
        "obs": torch.randn(*shape, TOP_OBS_DIM, generator=g),
        "action": torch.rand(*shape, 5, generator=g),
        "reward": torch.randn(*shape, generator=g),
        "next_obs": torch.randn(*shape, TOP_OBS_DIM, generator=g),
    }
    return group, batch


def _seed_round(parts):
    """One `update_seeds` round with `parts` as its critic and actor steps."""

    def update(group, batch, _generator):
        maddpg._critic_step, maddpg._actor_step = parts
        noise = [torch.Generator().manual_seed(10 + s) for s in range(group.seeds)]
        maddpg.update_seeds(group, batch, maddpg.update_draws(group, batch["obs"].shape[1], noise))

    return update


def _rate(update, group, batch, seconds: float) -> float:
    count, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        update(group, batch, None)
        count += 1
    return count / elapsed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--profile", default="paper")
    parser.add_argument("--chunks", type=int, default=6)
    parser.add_argument("--seconds", type=float, default=0.5, help="per chunk and variant")
    parser.add_argument("--seeds", type=int, default=0, help="S > 0: the seed-stacked update")
    parser.add_argument("--precision", default=None, help="the profile's hidden_precision")
    args = parser.parse_args()
    torch.set_num_threads(1)
    # the fused Adam kernel mutates its inputs in a way inductor refuses; the step stays eager
    torch.optim.Adam.step = torch.compiler.disable(torch.optim.Adam.step)
    nets.SeedAdam.step = torch.compiler.disable(nets.SeedAdam.step)
    # the reported scalars (.item()) in the graph, not constants that recompile every call
    torch._dynamo.config.capture_scalar_outputs = True
    profile = PROFILES[args.profile]
    if args.precision is not None:
        profile = dataclasses.replace(profile, hidden_precision=args.precision)
    load_before = os.getloadavg()
    if args.seeds > 0:
        eager_parts = (maddpg._critic_step, maddpg._actor_step)
        compiled_parts = tuple(torch.compile(part, dynamic=False) for part in eager_parts)
        eager, compiled_setup = (_seed_setup(profile, args.seeds) for _ in range(2))
        update, compiled = _seed_round(eager_parts), _seed_round(compiled_parts)
    else:
        eager, compiled_setup = _setup(profile), _setup(profile)
        update, compiled = update_group, torch.compile(update_group, dynamic=False)
    start = time.perf_counter()
    for _ in range(3):
        compiled(*compiled_setup, None)
    compile_s = time.perf_counter() - start
    update(*eager, None)
    rates: dict[str, list[float]] = {"eager": [], "compiled": []}
    for _ in range(args.chunks):
        rates["eager"].append(_rate(update, *eager, args.seconds))
        rates["compiled"].append(_rate(compiled, *compiled_setup, args.seconds))
    ratio = np.median(np.array(rates["compiled"]) / np.array(rates["eager"]))
    result = {
        "profile": profile.name,
        "seeds": args.seeds,
        "hidden_precision": profile.hidden_precision,
        "compile_s": compile_s,
        "eager_updates_per_s": float(np.median(rates["eager"])),
        "compiled_updates_per_s": float(np.median(rates["compiled"])),
        "compiled_over_eager": float(ratio),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
