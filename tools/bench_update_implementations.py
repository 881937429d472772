"""The MADDPG group update through autograd (`maddpg.update_group`) against the hand-written
backward with the fused Adam (`maddpg.update_group_fast`), for the paper's networks and the
wider and deeper ones the learning work uses: which of the two implementations to keep
(STYLE.md rule 11: a second, faster path lives only while it clearly pays).

    python tools/bench_update_implementations.py [--seconds 0.4] [--chunks 7]

3 agents, centralised critics, observations of 3 robots / 3 goals with the `paper` profile's
Cartesian inputs (24 per agent), one torch thread. The two are timed in alternating chunks and
each figure is the median over the chunks, so that other load on the machine hits both alike.
The hand-written path implements one critic, a softmax head and no sharing; the `strong`
profile's own update (twin critics, tanh head, shared parameters) runs only through autograd
and is timed for reference.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import numpy as np
import torch

from mh_mujoco.learn.maddpg import ActorCriticGroup, update_group, update_group_fast
from mh_mujoco.learn.nets import cartesian_dim
from mh_mujoco.learn.profiles import PROFILES

OBS_DIM = cartesian_dim(14)


def _setup(profile, samples: int):
    g = torch.Generator().manual_seed(0)
    group = ActorCriticGroup(
        num_agents=3, obs_dim=OBS_DIM, profile=profile, centralised=True, generator=g
    )
    batch = {
        "obs": torch.randn(samples, 3, OBS_DIM, generator=g),
        "action": torch.softmax(torch.randn(samples, 3, 5, generator=g), -1),
        "reward": torch.randn(samples, 3, generator=g),
        "next_obs": torch.randn(samples, 3, OBS_DIM, generator=g),
    }
    return group, batch, torch.Generator().manual_seed(1)


def _rate(update, setup, seconds: float) -> float:
    group, batch, generator = setup
    count, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        update(group, batch, generator)
        count += 1
    return count / elapsed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=0.4, help="per chunk and update")
    parser.add_argument("--chunks", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    paper = PROFILES["paper"]
    cases = {
        "paper 1x64, batch 1024": (paper, 1024),
        "1x64, batch 256": (paper, 256),
        "2x128, batch 1024": (dataclasses.replace(paper, hidden_layers=2, hidden_units=128), 1024),
        "2x128, batch 256": (dataclasses.replace(paper, hidden_layers=2, hidden_units=128), 256),
        "2x256, batch 256": (dataclasses.replace(paper, hidden_layers=2, hidden_units=256), 256),
    }
    load_before = os.getloadavg()
    rows = {}
    for name, (profile, samples) in cases.items():
        setups = {"autograd": _setup(profile, samples), "hand_written": _setup(profile, samples)}
        updates = {"autograd": update_group, "hand_written": update_group_fast}
        for key, setup in setups.items():
            _rate(updates[key], setup, 0.1)  # warm up
        rates: dict[str, list[float]] = {key: [] for key in setups}
        for _ in range(args.chunks):
            for key, setup in setups.items():
                rates[key].append(_rate(updates[key], setup, args.seconds))
        ratio = np.median(np.array(rates["hand_written"]) / np.array(rates["autograd"]))
        rows[name] = {
            "autograd_updates_per_s": float(np.median(rates["autograd"])),
            "hand_written_updates_per_s": float(np.median(rates["hand_written"])),
            "hand_written_over_autograd": float(ratio),
        }
    strong = _setup(PROFILES["strong"], PROFILES["strong"].batch_size)
    _rate(update_group, strong, 0.1)
    rows["strong profile (2x128 twin critics, shared, batch 256)"] = {
        "autograd_updates_per_s": _rate(update_group, strong, args.seconds * args.chunks),
        "hand_written_updates_per_s": None,
    }
    result = {"load_average_before": load_before, "load_average_after": os.getloadavg()}
    print(json.dumps(result | {"cases": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
