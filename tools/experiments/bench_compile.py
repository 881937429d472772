"""Does `torch.compile` of the update pay on this CPU? The MADDPG group update
(`maddpg.update_group`, 3 agents, the `paper` networks with Cartesian inputs, minibatch 1024,
one torch thread) eager against compiled (inductor, its C++ kernels; the fused Adam step and the
scalar reads stay eager, as graph breaks), timed in alternating chunks, median of each.

    python tools/experiments/bench_compile.py [--profile paper] [--chunks 6] [--seconds 0.5]

Prints the compile time (the first calls) and both rates. The compiled group and the eager one
start from the same weights and see the same minibatch.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import torch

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
    args = parser.parse_args()
    torch.set_num_threads(1)
    # the fused Adam kernel mutates its inputs in a way inductor refuses; the step stays eager
    torch.optim.Adam.step = torch.compiler.disable(torch.optim.Adam.step)
    # the reported scalars (.item()) in the graph, not constants that recompile every call
    torch._dynamo.config.capture_scalar_outputs = True
    profile = PROFILES[args.profile]
    load_before = os.getloadavg()
    eager, compiled_setup = _setup(profile), _setup(profile)
    compiled = torch.compile(update_group, dynamic=False)
    start = time.perf_counter()
    for _ in range(3):
        compiled(*compiled_setup, None)
    compile_s = time.perf_counter() - start
    update_group(*eager, None)
    rates: dict[str, list[float]] = {"eager": [], "compiled": []}
    for _ in range(args.chunks):
        rates["eager"].append(_rate(update_group, *eager, args.seconds))
        rates["compiled"].append(_rate(compiled, *compiled_setup, args.seconds))
    ratio = np.median(np.array(rates["compiled"]) / np.array(rates["eager"]))
    result = {
        "profile": profile.name,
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
