"""A sweep's cells as Ray tasks, for `python tools/reproduce.py --ray [--address ADDR]` (needs
the optional extra `mh_mujoco[ray]`; only the sweep's CLI imports this module).

Each cell (task, algorithm, seed under the protocol's profile and budget) is one Ray task that
runs `sweep.run_cell` on a worker: `mh-mujoco train ... [--resume]` into its own run dir under
the protocol's `out`, then `mh-mujoco eval` on the fixed evaluation episodes. A task reserves
`cpus_per_cell` CPUs and caps its OpenMP/BLAS and MuJoCo threads to them (torch trains on one
thread), so a node runs CPUs / cpus-per-cell cells at a time. A cell whose worker or trainer
died (a kill, the OOM killer, a lost node) is rerun up to `retries` times and resumes from its
latest checkpoint; the driver hands Ray only the cells without a finished eval.json, so finished
cells are never redone, and rerunning the same command after the driver itself was killed picks
up the rest.

Without an address Ray starts on this machine, a fresh instance with `local_slots` x
cpus-per-cell CPUs (it never joins a cluster started beside it). With an address the driver
joins a running cluster (`ray start --head` on one node, `ray start --address HEAD:6379` on the
others); every node must have this checkout and its virtual environment at the same path, and
`out` must be on storage every node sees (the driver reads the run dirs to write the results
file).
"""

from __future__ import annotations

import logging
import socket
import time
from collections.abc import Callable
from typing import Any

import ray

from mh_mujoco.learn.sweep import Job, Protocol, run_cell

PROGRESS_EVERY_S = 60.0
"""A progress line at least this often (and after every cell)."""


class SweepError(Exception):
    """A user's mistake in the Ray settings (no cluster at the address): exit status 2."""


def check_address(address: str) -> None:
    """SweepError unless a TCP connection to HOST:PORT (or ray://HOST:PORT) opens in 5 s."""
    if address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise SweepError(
            f"--address must be HOST:PORT, ray://HOST:PORT or auto, got {address!r} "
            "(`ray start --head` prints the head node's address)"
        )
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as exc:
        raise SweepError(
            f"no Ray cluster at {address} ({exc.strerror or exc}); start one with "
            "`ray start --head`, or drop --address to run Ray on this machine"
        ) from None


def connect(address: str | None, *, local_slots: int, cpus_per_cell: int) -> int:
    """Start local Ray (`local_slots` cells at a time) or join the cluster at `address`;
    returns the cells it runs at a time. Raises SweepError when that fails."""
    options: dict[str, Any] = {
        "include_dashboard": False,
        "log_to_driver": False,
        "logging_level": logging.ERROR,
    }
    if address is None:
        ray.init(
            address="local",
            num_cpus=local_slots * cpus_per_cell,
            object_store_memory=100 * 2**20,  # cells return a number; their files go to out
            **options,
        )
    else:
        check_address(address)
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise SweepError(
                f"cannot join the Ray cluster at {address}: {' '.join(str(exc).split())}"
            ) from None
    slots = int(ray.cluster_resources().get("CPU", 0) // cpus_per_cell)
    if slots < 1:
        cpus = ray.cluster_resources().get("CPU", 0)
        ray.shutdown()
        raise SweepError(
            f"the Ray cluster has {cpus:g} CPUs, fewer than --cpus-per-cell {cpus_per_cell}; "
            "lower --cpus-per-cell"
        )
    return slots


def clock(seconds: float) -> str:
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{secs:02d}"


def run_cells(
    protocol: Protocol,
    jobs: list[Job],
    *,
    address: str | None,
    local_slots: int,
    retries: int,
    cost: Callable[[Job], float],
    report: Callable[[Job, float], None],
) -> list[tuple[Job, str]]:
    """Run `jobs` as Ray tasks, in the order given (the longest first); `report(job, seconds)`
    as each finishes, with a progress line (done / running / queued / failed, ETA). Returns the
    cells that failed after their retries, each with the reason. Raises SweepError when Ray
    cannot start or join."""
    slots = connect(address, local_slots=local_slots, cpus_per_cell=protocol.cpus_per_cell)
    where = "local Ray" if address is None else f"the Ray cluster at {address}"
    print(f"{len(jobs)} cells on {where}, {slots} at a time", flush=True)
    task = ray.remote(num_cpus=protocol.cpus_per_cell, max_retries=retries, retry_exceptions=True)(
        run_cell
    )
    pending = {task.remote(protocol, job): job for job in jobs}
    failed: list[tuple[Job, str]] = []
    seconds_per_cost: list[float] = []  # of the cells trained in this sweep
    start = last_line = time.monotonic()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=PROGRESS_EVERY_S)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    seconds = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    lines = [line for line in str(exc).splitlines() if line.strip()]
                    failed.append((job, lines[-1].strip() if lines else type(exc).__name__))
                    continue
                if seconds is not None:
                    report(job, seconds)
                    seconds_per_cost.append(seconds / cost(job))
            if ready or time.monotonic() - last_line >= PROGRESS_EVERY_S:
                last_line = time.monotonic()
                running = min(len(pending), slots)
                eta = "--"
                if seconds_per_cost:
                    rate = sum(seconds_per_cost) / len(seconds_per_cost)
                    eta = clock(rate * sum(cost(job) for job in pending.values()) / slots)
                print(
                    f"progress: {len(jobs) - len(pending) - len(failed)}/{len(jobs)} cells done, "
                    f"{running} running, {len(pending) - running} queued, {len(failed)} failed, "
                    f"{clock(last_line - start)} elapsed, ETA {eta}",
                    flush=True,
                )
    finally:
        ray.shutdown()
    return failed
