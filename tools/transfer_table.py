"""Trained policies and the scripted heuristic on the shipped arenas and on generated arenas no
run trained on: the generalisation table's results file.

    python tools/transfer_table.py [--policy [LABEL=]POLICY[,POLICY...]]... [--per-style 5]
        [--first-seed 9000] [--episodes 200] [--seed 100000] [--arenas-dir runs/transfer_arenas]
        [--out docs/results/transfer_bundled.json] [--jobs N] [--force] [--dry-run]

POLICY is a bundled policy's name (assets/checkpoints/NAME) or a run dir; one `--policy` is one
row of the table, and several comma-separated run dirs are its seeds (`--policy
one=runs/a/s0,runs/a/s1,runs/a/s2`). Without --policy: the bundled
spread_high_nearest_path_mhddpg. Makes `--per-style` arenas of each style of `mh-mujoco
make-arena` (with --meshes; seeds first-seed, first-seed + 1, ...), then runs, for each of them
and for the shipped arenas,

    mh-mujoco eval POLICY --arena FILE --episodes 200 --seed 100000 --json       # every seed
    mh-mujoco eval TASK --policy heuristic --arena FILE --episodes 200 --seed 100000 --json

(TASK: the first row's task), and writes one results file with every command and its figures:
per row and arena each seed's success at 0.1/0.2/0.3 m, coverage, contacts and worst-goal
distance, and the seed mean; per row the shipped arenas, each style's and all generated arenas'
mean and worst arena (`tools/results_tables.py --generalisation FILE` prints the table, with
bootstrap intervals). A run dir's training commands (its commands.jsonl) and training seconds
are stored beside its row. The commands run in this process (`mh_mujoco.cli.main`), exactly as
typed; the file stores them with shlex.join.
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import contextlib
import csv
import io
import json
import shlex
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from mh_mujoco.cli import main  # noqa: E402
from mh_mujoco.files import atomic_write_text  # noqa: E402
from mh_mujoco.sim.generate import STYLES  # noqa: E402

SHIPPED = ("low", "mid", "high", "warehouse")
KEYS = (
    "success_rate",
    "success_rate_at_0.2m",
    "success_rate_at_0.3m",
    "coverage",
    "collisions_mean",
    "obstacle_hits_mean",
    "worst_goal_distance_median_m",
)
DEFAULT_POLICY = "spread_high_nearest_path_mhddpg"
HEURISTIC = "heuristic"


def run(argv: list[str]) -> dict | None:
    """`mh-mujoco ARGV` in this process: its --json object (None for a command without)."""
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(argv)
    if code != 0:
        raise SystemExit(f"`mh-mujoco {shlex.join(argv)}` failed with exit status {code}")
    return json.loads(buffer.getvalue()) if "--json" in argv else None


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def evaluator(jobs: int):
    """Where the evaluations run: this process (jobs 1), or `jobs` forked worker processes of
    one torch thread each (an evaluation's figures do not depend on where it runs)."""
    if jobs == 1:
        return _InProcess()
    import multiprocessing

    return concurrent.futures.ProcessPoolExecutor(
        jobs, mp_context=multiprocessing.get_context("fork"), initializer=_one_thread
    )


class _InProcess(concurrent.futures.Executor):
    """An executor that runs each call when its result is first asked for, in this process."""

    def submit(self, fn, /, *args, **kwargs):
        future = _LazyFuture(lambda: fn(*args, **kwargs))
        return future


class _LazyFuture:
    def __init__(self, call) -> None:
        self._call, self._done, self._value = call, False, None

    def result(self):
        if not self._done:
            self._value, self._done = self._call(), True
        return self._value


def figures(result: dict) -> dict:
    return {key: result[key] for key in KEYS}


def policy_dir(name: str) -> Path:
    """A run dir as given, else the bundled policy of that name."""
    if Path(name).is_dir():
        return Path(name)
    bundled = ROOT / "assets" / "checkpoints" / name
    with contextlib.suppress(ValueError):  # as the stored commands' relative path from the root
        return bundled.relative_to(Path.cwd())
    return bundled


def parse_rows(values: list[str]) -> dict[str, list[Path]]:
    """`--policy` values -> {label: [policy dirs]}; SystemExit(2) naming a bad one."""
    rows: dict[str, list[Path]] = {}
    for value in values or [DEFAULT_POLICY]:
        label, sep, dirs = value.partition("=")
        if not sep:
            label, dirs = value, value
        paths = [policy_dir(part) for part in dirs.split(",") if part]
        missing = [str(p) for p in paths if not (p / "config.json").is_file()]
        if not label or not paths or missing or label == HEURISTIC or label in rows:
            print(
                f"error: --policy {value!r}: give [LABEL=]POLICY[,POLICY...], each POLICY a run "
                "dir or a bundled policy's name, labels distinct and not 'heuristic'"
                + (f" ({', '.join(missing)} has no config.json)" if missing else ""),
                file=sys.stderr,
            )
            raise SystemExit(2)
        rows[label] = paths
    return rows


def training_record(run_dir: Path) -> dict:
    """What trained a run dir: its commands.jsonl lines and its metrics.csv's last wall_s."""
    record: dict = {"run_dir": str(run_dir)}
    commands = run_dir / "commands.jsonl"
    if commands.is_file():
        record["commands"] = [
            json.loads(line)["command"] for line in commands.read_text().splitlines() if line
        ]
    metrics = run_dir / "metrics.csv"
    if metrics.is_file():
        with metrics.open(newline="") as handle:
            last = next(iter(collections.deque(csv.DictReader(handle), maxlen=1)), None)
        if last is not None:
            record["trained_episodes"] = int(last["episode"])
            record["train_wall_s"] = float(last["wall_s"])
    return record


def seed_mean(per_seed: list[dict]) -> dict:
    """Each figure's mean over a row's seeds on one arena."""
    return {key: sum(s[key] for s in per_seed) / len(per_seed) for key in KEYS}


def summarise_rows(labels: list[str], arenas: list[dict]) -> dict:
    """Per row: each shipped arena's seed-mean success, and per style and over all generated
    arenas the mean and the worst arena's seed-mean success."""
    summary = {}
    for label in labels:
        part = {"shipped": {}}
        for row in arenas:
            if row["style"] == "shipped":
                part["shipped"][row["arena"]] = row["rows"][label]["mean"]["success_rate"]
        for style in (*STYLES, "all_generated"):
            rows = [
                r
                for r in arenas
                if r["style"] != "shipped" and style in (r["style"], "all_generated")
            ]
            if not rows:
                continue
            means = [(r["rows"][label]["mean"]["success_rate"], r["arena"]) for r in rows]
            worst = min(means)
            part[style] = {
                "success_rate_mean": sum(m for m, _ in means) / len(means),
                "success_rate_worst": worst[0],
                "worst_arena": worst[1],
                "arenas": len(means),
            }
        summary[label] = part
    return summary


def main_tool(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="[LABEL=]POLICY[,POLICY...]",
        help="one row: a bundled policy or run dir, or its seeds' run dirs (repeatable; "
        f"default {DEFAULT_POLICY})",
    )
    parser.add_argument("--per-style", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=9000)
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=100_000)
    parser.add_argument("--arenas-dir", default="runs/transfer_arenas")
    parser.add_argument("--out", default="docs/results/transfer_bundled.json")
    parser.add_argument(
        "--jobs", type=int, default=1, help="evaluations side by side (worker processes)"
    )
    parser.add_argument("--force", action="store_true", help="replace an existing --out file")
    parser.add_argument("--dry-run", action="store_true", help="print the commands, run nothing")
    args = parser.parse_args(argv)
    if args.per_style < 0 or args.episodes < 1 or args.jobs < 1:
        parser.error("--per-style must be >= 0, --episodes and --jobs >= 1")

    rows = parse_rows(args.policy)
    if Path(args.out).exists() and not (args.force or args.dry_run):
        print(f"error: --out {args.out} exists; name a new file or add --force", file=sys.stderr)
        return 2
    tasks = {
        label: json.loads((dirs[0] / "config.json").read_text())["task"]["name"]
        for label, dirs in rows.items()
    }
    task = next(iter(tasks.values()))  # the heuristic plays the first row's task
    arenas_dir = Path(args.arenas_dir)
    targets: list[tuple[str, str, int | None, list[str] | None]] = [
        (name, "shipped", None, None) for name in SHIPPED
    ]
    makes = []
    for style in STYLES if args.per_style else ():
        make = ["make-arena", "--seed", str(args.first_seed), "--count", str(args.per_style)]
        make += ["--style", style, "--meshes", "--out", str(arenas_dir), "--force"]
        makes.append(make)
        for seed in range(args.first_seed, args.first_seed + args.per_style):
            targets.append((str(arenas_dir / f"{style}_{seed}.xml"), style, seed, make))
    common = ["--episodes", str(args.episodes), "--seed", str(args.seed), "--json"]

    def commands(arena: str) -> dict[str, list[list[str]]]:
        per_row = {
            label: [["eval", str(d), "--arena", arena, *common] for d in dirs]
            for label, dirs in rows.items()
        }
        return {
            **per_row,
            HEURISTIC: [["eval", task, "--policy", "heuristic", "--arena", arena, *common]],
        }

    if args.dry_run:
        for make in makes:
            print(shlex.join(["mh-mujoco", *make]))
        for arena, *_ in targets:
            for argvs in commands(arena).values():
                for words in argvs:
                    print(shlex.join(["mh-mujoco", *words]))
        return 0

    arenas_dir.mkdir(parents=True, exist_ok=True)
    for make in makes:
        start = time.perf_counter()
        run(make)
        print(f"made {args.per_style} {make[make.index('--style') + 1]} arenas in "
              f"{time.perf_counter() - start:.0f} s", flush=True)  # fmt: skip
    arenas = []
    start = time.perf_counter()
    with evaluator(args.jobs) as pool:
        # every evaluation submitted at once; results are read back in the table's order
        futures = {
            (arena, label, i): pool.submit(run, words)
            for arena, *_ in targets
            for label, argvs in commands(arena).items()
            for i, words in enumerate(argvs)
        }
        for arena, style, seed, make in targets:
            entry = {
                "arena": arena,
                "style": style,
                "seed": seed,
                "make_command": None if make is None else shlex.join(["mh-mujoco", *make]),
                "rows": {},
            }
            for label, argvs in commands(arena).items():
                per_seed = [
                    {
                        **figures(futures[arena, label, i].result()),
                        "command": shlex.join(["mh-mujoco", *words]),
                    }
                    for i, words in enumerate(argvs)
                ]
                entry["rows"][label] = {"per_seed": per_seed, "mean": seed_mean(per_seed)}
            arenas.append(entry)
            shown = "   ".join(
                f"{label} {100 * part['mean']['success_rate']:5.1f} %"
                for label, part in entry["rows"].items()
            )
            print(f"{arena:<40} {shown}", flush=True)
    labels = [*rows, HEURISTIC]
    result = {
        "description": (
            f"{', '.join(rows)} and the scripted heuristic on the shipped arenas and on "
            f"{args.per_style} generated arenas of each style (make-arena --meshes, seeds "
            f"{args.first_seed}..{args.first_seed + args.per_style - 1}), each policy's task with "
            f"only its arena replaced; {args.episodes} episodes from seed {args.seed} per arena "
            "and seed, success at 0.1 m"
        ),
        "command": shlex.join(["python", "tools/transfer_table.py", *argv]),
        "date": time.strftime("%Y-%m-%d"),
        "episodes": args.episodes,
        "seed": args.seed,
        "eval_wall_s": round(time.perf_counter() - start, 1),
        "policies": {
            label: {
                "task": tasks[label],
                "seeds": len(dirs),
                "training": [training_record(d) for d in dirs],
            }
            for label, dirs in rows.items()
        },
        "heuristic_task": task,
        "summary": summarise_rows(labels, arenas),
        "arenas": arenas,
    }
    atomic_write_text(Path(args.out), json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main_tool())
