"""The wall time of a sweep on 1..n nodes, from the per-cell times a results file measured.

    python tools/experiments/sweep_ray_plan.py docs/results/paper.json --eval-s 15 --ray-s 10 --nodes 1,2,4,8,16
    python tools/experiments/sweep_ray_plan.py --measure-ray    # local Ray's fixed cost, as --ray starts it

Each cell of the file (main table and ablations, `seeds` cells of `train_wall_s_mean` each)
costs its training time plus `--eval-s` (its `eval` of the protocol's episodes); the cells are
independent, so a sweep is list scheduling, longest first (as `tools/reproduce.py` submits
them), on nodes x `--slots-per-node` slots, plus `--ray-s` to start Ray and the driver's own work
(the scripted policies' evaluation: 2 per task, `--eval-s` each, and the plots are not counted).
The per-cell times of docs/results/*.json were measured with 2 cells side by side on this 2-core
machine, so they hold for nodes like it that run 2 cells each. `--episodes` and `--seeds` scale
the protocol: a cell's time in proportion to its episodes (training time per episode is flat
over a run: docs/BENCHMARKS.md, memory over a long run), seeds as copies of the cell.
"""

from __future__ import annotations

import argparse
import heapq
import json
import sys
import time
from pathlib import Path


def cell_times(results: dict, episodes: int | None, seeds: int | None) -> list[float]:
    """Training seconds of every cell of a results file, scaled to `episodes` and `seeds`."""
    times = []
    for section in (results, results.get("ablations", {})):
        for task, algos in section.items():
            if task in ("protocol", "references", "ablations"):
                continue
            for cell in algos.values():
                scale = episodes / cell["episodes"] if episodes else 1.0
                times += [cell["train_wall_s_mean"] * scale] * (seeds or cell["seeds"])
    return times


def makespan(durations: list[float], slots: int) -> float:
    """List scheduling, longest first, on `slots` identical slots."""
    finish = [0.0] * slots
    for duration in sorted(durations, reverse=True):
        heapq.heapreplace(finish, finish[0] + duration)
    return max(finish)


def measure_ray(tasks: int = 20) -> None:
    """Print the seconds local Ray takes to start (as `reproduce.py --ray` starts it), to run
    `tasks` no-op tasks one CPU each, and to shut down."""
    start = time.monotonic()
    import ray

    from mh_mujoco.learn.sweep_ray import connect

    imported = time.monotonic()
    connect(None, local_slots=2, cpus_per_cell=1)
    started = time.monotonic()
    ray.get([ray.remote(num_cpus=1)(lambda i: i).remote(i) for i in range(tasks)])
    ran = time.monotonic()
    ray.shutdown()
    print(
        f"import {imported - start:.1f} s, start {started - imported:.1f} s, {tasks} no-op tasks "
        f"{ran - started:.2f} s, shutdown {time.monotonic() - ran:.1f} s"
    )


def clock(seconds: float) -> str:
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="*", help="results files whose cells make the sweep")
    parser.add_argument("--measure-ray", action="store_true", help="time local Ray's start/stop")
    parser.add_argument("--eval-s", type=float, default=15.0, help="seconds of one cell's eval")
    parser.add_argument("--ray-s", type=float, default=10.0, help="seconds to start/stop Ray")
    parser.add_argument("--slots-per-node", type=int, default=2, help="cells a node runs at once")
    parser.add_argument("--nodes", default="1,2,4,8,16", help="comma-separated node counts")
    parser.add_argument("--episodes", type=int, default=None, help="scale cells to this budget")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per cell instead")
    args = parser.parse_args(argv)
    if args.measure_ray:
        measure_ray()
        return 0
    if not args.results:
        parser.error("give results files (docs/results/*.json) or --measure-ray")
    try:
        node_counts = [int(n) for n in args.nodes.split(",")]
    except ValueError:
        parser.error(f"--nodes must be comma-separated integers, got {args.nodes!r}")
    durations: list[float] = []
    tasks: set[str] = set()
    for name in args.results:
        try:
            results = json.loads(Path(name).read_text())
            durations += [t + args.eval_s for t in cell_times(results, args.episodes, args.seeds)]
        except (OSError, ValueError, KeyError) as exc:
            print(f"error: {name} is not a readable results file ({exc})", file=sys.stderr)
            return 2
        tasks |= set(results.get("references", {}))
    driver = args.ray_s + 2 * len(tasks) * args.eval_s
    print(
        f"{len(durations)} cells, {sum(durations) / 3600:.2f} cell-hours, longest "
        f"{max(durations) / 60:.1f} min; driver {driver:.0f} s"
    )
    print("| nodes | slots | wall | speed-up |\n|---|---|---|---|")
    one = makespan(durations, args.slots_per_node) + driver
    for nodes in node_counts:
        slots = nodes * args.slots_per_node
        wall = makespan(durations, slots) + driver
        print(f"| {nodes} | {slots} | {clock(wall)} | {one / wall:.1f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
