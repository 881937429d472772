"""Markdown tables of the results files in docs/results/ (written by tools/reproduce.py).

    python tools/results_tables.py --headline           # the table that opens docs/RESULTS.md
    python tools/results_tables.py --headline --short   # README's table
    python tools/results_tables.py [docs/results/paper.json]
    python tools/results_tables.py docs/results/paper.json --assigned docs/results/assigned.json
    python tools/results_tables.py docs/results/strong.json --strong
    python tools/results_tables.py docs/results/generalisation.json --generalisation

--headline prints the benchmark's headline from the files named in HEADLINE: per arena the best
MH-DDPG configuration, MADDPG and DDPG with the same task options, the scripted heuristic and the
`paper` profile; tests/test_report.py holds docs/RESULTS.md and README.md to its output. Without
it, the paper comparison, the detail table, the scripted references and the ablations of one
file; with --assigned, only the assigned-goal table instead (each `<task>_assigned` cell of that
file beside the coverage-reward cell of its base task in the first file) and its per-seed line.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PAPER_SUCCESS = {  # Fig. 8, average success during learning (%), 150,000 episodes
    "spread_low": {"ddpg": "fails", "maddpg": "74.18", "mhddpg": "82.15"},
    "spread_mid": {"ddpg": "fails", "maddpg": "56.08", "mhddpg": "73.18"},
    "spread_high": {"ddpg": "fails", "maddpg": "44.18", "mhddpg": "72.99"},
}
ALGO_NAMES = {"ddpg": "DDPG", "maddpg": "MADDPG", "mhddpg": "MH-DDPG"}
RESULTS_DIR = Path(__file__).resolve().parents[1] / "docs" / "results"


@dataclass(frozen=True, kw_only=True)
class Entry:
    """One headline figure: a cell of a results file in docs/results/."""

    learner: str
    """the row's name in the table"""
    file: str
    """the results file's name in docs/results/"""
    task: str
    """the cell's task (a key of the file, or of its "ablations")"""
    variant: str | None = None
    """the cell's algorithm or ablation variant ("mhddpg:FIELD=VALUE,..."); None: the file's
    scripted heuristic on the task (its "references")"""


_PATH = "task.goal_view=path,reward.goal_distance=geodesic,hindsight_goals=final"
_TOP = "upper_noise_scale=0.1667,hindsight_goals=final"
HEADLINE: dict[str, tuple[Entry, ...]] = {
    "low": (
        Entry(
            learner="MH-DDPG",
            file="top_levers_15k.json",
            task="spread_low_nearest",
            variant=f"mhddpg:{_TOP}",
        ),
        Entry(
            learner="MADDPG",
            file="nearest_bonus_15k.json",
            task="spread_low_nearest",
            variant="maddpg",
        ),
        Entry(
            learner="DDPG",
            file="nearest_bonus_flat.json",
            task="spread_low_nearest",
            variant="ddpg",
        ),
        Entry(learner="heuristic", file="top_levers_15k.json", task="spread_low_nearest"),
        Entry(
            learner="MH-DDPG, `paper` profile",
            file="paper.json",
            task="spread_low",
            variant="mhddpg",
        ),
    ),
    "mid": (
        Entry(
            learner="MH-DDPG",
            file="path_mid_15k.json",
            task="spread_mid_nearest_path",
            variant=f"mhddpg:{_TOP}",
        ),
        Entry(
            learner="MADDPG",
            file="path_maddpg_10k.json",
            task="spread_mid_nearest_path",
            variant=f"maddpg:{_PATH}",
        ),
        Entry(
            learner="DDPG",
            file="path_ddpg_10k.json",
            task="spread_mid_nearest_path",
            variant=f"ddpg:{_PATH}",
        ),
        Entry(learner="heuristic", file="path_mid_15k.json", task="spread_mid_nearest_path"),
        Entry(
            learner="MH-DDPG, `paper` profile",
            file="paper.json",
            task="spread_mid",
            variant="mhddpg",
        ),
    ),
    "high": (
        Entry(
            learner="MH-DDPG",
            file="path_subbonus_high_15k.json",
            task="spread_high_nearest_path",
            variant=f"mhddpg:{_TOP},hindsight_subgoals=final,reward.subgoal_bonus=3.0",
        ),
        Entry(
            learner="MADDPG",
            file="path_maddpg_10k.json",
            task="spread_high_nearest_path",
            variant=f"maddpg:{_PATH}",
        ),
        Entry(
            learner="DDPG",
            file="path_ddpg_10k.json",
            task="spread_high_nearest_path",
            variant=f"ddpg:{_PATH}",
        ),
        Entry(
            learner="heuristic", file="path_subbonus_high_15k.json", task="spread_high_nearest_path"
        ),
        Entry(
            learner="MH-DDPG, `paper` profile",
            file="paper.json",
            task="spread_high",
            variant="mhddpg",
        ),
    ),
}


def algo_name(variant: str) -> str:
    """'maddpg' -> 'MADDPG'; an ablation variant 'maddpg:twin_critics=False' ->
    'MADDPG (`twin_critics=False`)' (reproduce.py --ablation TASK:ALGO:FIELD=VALUE,...)."""
    algo, _, changes = variant.partition(":")
    name = ALGO_NAMES[algo]
    return f"{name} (`{changes.replace(',', ', ')}`)" if changes else name


def pct(value: float) -> str:
    return f"{100 * value:.1f}"


def pm(cell: dict, key: str) -> str:
    return f"{pct(cell[key + '_mean'])} ± {pct(cell[key + '_std'])}"


def row(*cells: str) -> str:
    return "| " + " | ".join(cells) + " |"


def per_seed(values: list[float], scale: float, digits: int) -> str:
    return " / ".join(f"{scale * v:.{digits}f}" for v in values)


def assigned_table(results: dict, assigned: dict) -> None:
    """The assigned-goal table of docs/RESULTS.md: each assigned cell under its base task's."""
    header = (
        "task",
        "algorithm",
        "success 0.1 m (%)",
        "0.2 m",
        "0.3 m",
        "coverage (%)",
        "worst-goal (m)",
        "return (its own reward)",
    )
    print(row(*header))
    print(row(*["---"] * len(header)))

    def cells(cell: dict, bold: bool) -> list[str]:
        figures = [
            pm(cell, "success"),
            pct(cell["success_rate_at_0.2m_mean"]),
            pct(cell["success_rate_at_0.3m_mean"]),
            pct(cell["coverage_mean"]),
            f"{cell['worst_goal_distance_median_m_mean']:.2f}",
        ]
        if bold:
            figures = [f"**{f}**" for f in figures]
        return figures + [f"{cell['return_mean']:.1f}"]

    notes = []
    for task in (t for t in assigned if t.endswith("_assigned")):
        base = task.removesuffix("_assigned")
        for algo in ("maddpg", "mhddpg", "ddpg"):
            if algo not in assigned[task]:
                continue
            cell = assigned[task][algo]
            reference = results.get(base, {}).get(algo)
            if reference is not None:
                print(row(f"{base} (coverage reward)", algo_name(algo), *cells(reference, False)))
            # bold: the assigned cell succeeds at 0.1 m by more than 5 points above its base
            better = reference is not None and (
                cell["success_mean"] > reference["success_mean"] + 0.05
            )
            print(row(task, algo_name(algo), *cells(cell, better)))
            notes.append(
                f"{algo_name(algo)}'s success is {per_seed(cell['success_per_seed'], 100, 1)} % "
                f"and its coverage {per_seed(cell['coverage_per_seed'], 100, 1)} %"
            )
    print(f"\n(Per seed, {'; '.join(notes)}.)")


def bootstrap_ci(rates: list[float], episodes: int, reps: int = 10_000) -> tuple[float, float]:
    """95 % two-stage bootstrap interval of a success rate's mean over seeds and episodes
    (interval estimates over runs, as rliable recommends): resample the seeds, then each chosen
    seed's `episodes` Bernoulli outcomes (the rate fixes them: success is 0 or 1 per episode).
    At 0 % or 100 % in every seed the interval has no width. Seeded, so the table is the same
    on every run."""
    rng = np.random.default_rng(0)
    rates_arr = np.asarray(rates, dtype=float)
    seeds = rng.integers(0, len(rates_arr), size=(reps, len(rates_arr)))
    means = (rng.binomial(episodes, rates_arr[seeds]) / episodes).mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def strong_table(results: dict) -> None:
    """The table of docs/RESULTS.md ("The configurations that solve the tasks"): every cell and ablation
    of a results file, with the 95 % bootstrap interval of the 0.1 m success."""
    protocol = results["protocol"]
    print(
        f"Protocol: {protocol['episodes']} training episodes per run, B = "
        f"{protocol['num_envs']}, profile `{protocol['profile']}`"
        + (f" with update_every {protocol['update_every']}" if protocol.get("update_every") else "")
        + f", {protocol['eval_episodes']} evaluation episodes from seed "
        f"{protocol['eval_seed']}.\n"
    )
    header = (
        "task",
        "algorithm",
        "seeds",
        "success 0.1 m (%) [95 % CI]",
        "0.2 m",
        "0.3 m",
        "coverage (%)",
        "worst-goal (m)",
        "robot-pair contacts",
        "obstacle contacts",
        "train wall (s)",
    )
    print(row(*header))
    print(row(*["---"] * len(header)))
    cells = [
        (task, algo, cell)
        for task in results
        if task.startswith("spread_")
        for algo, cell in results[task].items()
    ]
    cells += [
        (task, algo, cell)
        for task, algos in results.get("ablations", {}).items()
        for algo, cell in algos.items()
    ]
    for task, algo, cell in cells:
        low, high = bootstrap_ci(cell["success_per_seed"], protocol["eval_episodes"])
        print(
            row(
                task,
                algo_name(algo),
                str(len(cell["success_per_seed"])),
                f"{pct(cell['success_mean'])} [{pct(low)}, {pct(high)}]",
                pct(cell["success_rate_at_0.2m_mean"]),
                pct(cell["success_rate_at_0.3m_mean"]),
                pct(cell["coverage_mean"]),
                f"{cell['worst_goal_distance_median_m_mean']:.2f}",
                f"{cell['collisions_mean']:.2f}",
                f"{cell['obstacle_hits_mean']:.2f}",
                f"{cell['train_wall_s_mean']:.0f}",
            )
        )


def headline_cell(entry: Entry, results_dir: Path) -> tuple[dict, dict]:
    """(the results file, its cell) of one headline entry; a heuristic's cell is its reference."""
    results = json.loads((results_dir / entry.file).read_text())
    if entry.variant is None:
        return results, results["references"][entry.task]["heuristic"]
    table = results if entry.task in results else results["ablations"]
    return results, table[entry.task][entry.variant]


def headline_success(entry: Entry, results_dir: Path) -> str:
    """'93.5 % [89.5, 97.3]': the mean success at 0.1 m over seeds with its 95 % bootstrap
    interval; a heuristic's single rate has none."""
    results, cell = headline_cell(entry, results_dir)
    if entry.variant is None:
        return f"{pct(cell['success_rate'])} %"
    low, high = bootstrap_ci(cell["success_per_seed"], results["protocol"]["eval_episodes"])
    return f"{pct(cell['success_mean'])} % [{pct(low)}, {pct(high)}]"


def headline_options(entry: Entry) -> str:
    """The task and the options beyond it, as a reader types them after `--set`."""
    changes = (entry.variant or "").partition(":")[2]
    return f"`{entry.task}`" + (f" with `{changes.replace(',', ', ')}`" if changes else "")


def headline_table(results_dir: Path = RESULTS_DIR) -> list[str]:
    """The headline of docs/RESULTS.md: one row per arena and learner, with its results file."""
    lines = [
        row(
            "arena",
            "learner",
            "task and options",
            "episodes",
            "seeds",
            "success at 0.1 m [95 % CI]",
            "results file",
        ),
        row(*["---"] * 7),
    ]
    for arena, entries in HEADLINE.items():
        for entry in entries:
            results, cell = headline_cell(entry, results_dir)
            episodes = results["protocol"]["episodes"]
            heuristic = entry.variant is None
            lines.append(
                row(
                    arena,
                    entry.learner,
                    headline_options(entry),
                    "-" if heuristic else f"{episodes:,}",
                    "-" if heuristic else str(len(cell["success_per_seed"])),
                    headline_success(entry, results_dir),
                    f"`docs/results/{entry.file}`",
                )
            )
    return lines


def headline_short(results_dir: Path = RESULTS_DIR) -> list[str]:
    """README's table: one row per arena, success at 0.1 m of each learner."""
    learners = [entry.learner for entry in HEADLINE["low"]]
    lines = [row("arena", *learners), row(*["---"] * (len(learners) + 1))]
    for arena, entries in HEADLINE.items():
        cells = []
        for entry in entries:
            results, cell = headline_cell(entry, results_dir)
            figure = headline_success(entry, results_dir).split(" [")[0]
            if entry.variant is not None:
                figure += f" ({results['protocol']['episodes'] // 1000}k)"
            cells.append(f"**{figure}**" if entry.learner == "MH-DDPG" else figure)
        lines.append(row(arena, *cells))
    return lines


def generalisation_table(results: dict) -> list[str]:
    """The generalisation table of a `tools/transfer_table.py` results file: per arena (the
    shipped ones, then each style's generated arenas and all of them) each row's success at
    0.1 m, the seed mean with its 95 % bootstrap interval on a single arena, the mean and the
    worst arena (its seed mean) over generated ones; then the first row's other figures."""
    labels = [*results["policies"], "heuristic"]
    episodes = results["episodes"]

    def title(label: str) -> str:
        if label == "heuristic":
            return "scripted heuristic"
        seeds = results["policies"][label]["seeds"]
        return f"`{label}` ({seeds} seed{'s' if seeds > 1 else ''})"

    lines = [row("arena", *map(title, labels)), row(*["---"] * (len(labels) + 1))]
    for arena in results["arenas"]:
        if arena["style"] != "shipped":
            continue
        cells = []
        for label in labels:
            rates = [s["success_rate"] for s in arena["rows"][label]["per_seed"]]
            low, high = bootstrap_ci(rates, episodes)
            mean = sum(rates) / len(rates)
            cells.append(f"{pct(mean)} %" + (f" [{pct(low)}, {pct(high)}]" if high > low else ""))
        lines.append(row(arena["arena"], *cells))
    for style, part in results["summary"][labels[0]].items():
        if style == "shipped":
            continue
        name = "all generated" if style == "all_generated" else style
        cells = []
        for label in labels:
            figure = results["summary"][label][style]
            cells.append(
                f"{pct(figure['success_rate_mean'])} % ({pct(figure['success_rate_worst'])})"
            )
        count = part["arenas"]
        lines.append(row(f"{name}: {count} arena{'s' if count > 1 else ''}, mean (worst)", *cells))
    first = labels[0]
    lines.append("")
    for label, policy in results["policies"].items():
        runs = policy["training"]
        trained = sorted({r["trained_episodes"] for r in runs if "trained_episodes" in r})
        walls = [f"{r['train_wall_s']:,.0f}" for r in runs if "train_wall_s" in r]
        if trained and walls:
            lines.append(
                f"- `{label}` (task `{policy['task']}`): {' / '.join(f'{t:,}' for t in trained)} "
                f"training episodes, {' / '.join(walls)} s of training per run."
            )
    lines += [
        "",
        f"`{first}`, mean over its seeds per arena (generated arenas: mean over them):",
        "",
        row(
            "arena",
            "0.1 m (%)",
            "0.2 m",
            "0.3 m",
            "coverage (%)",
            "robot-pair contacts",
            "obstacle contacts",
            "worst-goal (m)",
        ),  # fmt: skip
        row(*["---"] * 8),
    ]
    groups: dict[str, list[dict]] = {}
    for arena in results["arenas"]:
        key = arena["arena"] if arena["style"] == "shipped" else f"{arena['style']} (generated)"
        groups.setdefault(key, []).append(arena["rows"][first]["mean"])
    for key, means in groups.items():
        avg = {k: sum(m[k] for m in means) / len(means) for k in means[0]}
        lines.append(
            row(
                key,
                *(
                    pct(avg[k])
                    for k in (
                        "success_rate",
                        "success_rate_at_0.2m",
                        "success_rate_at_0.3m",
                        "coverage",
                    )
                ),  # fmt: skip
                f"{avg['collisions_mean']:.2f}",
                f"{avg['obstacle_hits_mean']:.2f}",
                f"{avg['worst_goal_distance_median_m']:.3f}",
            )
        )
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("results", nargs="?", default="docs/results/paper.json")
    parser.add_argument(
        "--headline",
        action="store_true",
        help="the headline table of docs/RESULTS.md, from the files in docs/results/",
    )
    parser.add_argument(
        "--short", action="store_true", help="with --headline: README's one row per arena"
    )
    parser.add_argument("--assigned", help="results of the assigned-goal tasks (their table only)")
    parser.add_argument(
        "--strong", action="store_true", help="the one table of a results file, with 95 %% CIs"
    )
    parser.add_argument(
        "--generalisation",
        action="store_true",
        help="the generalisation table of a tools/transfer_table.py results file",
    )
    args = parser.parse_args()
    if args.generalisation:
        print("\n".join(generalisation_table(json.loads(Path(args.results).read_text()))))
        return 0
    if args.short and not args.headline:
        parser.error("--short goes with --headline")
    if args.headline:
        print("\n".join(headline_short() if args.short else headline_table()))
        return 0
    results = json.loads(Path(args.results).read_text())
    if args.strong:
        strong_table(results)
        return 0
    if args.assigned:
        assigned_table(results, json.loads(Path(args.assigned).read_text()))
        return 0
    protocol = results["protocol"]
    tasks = [t for t in results if t.startswith("spread_") and t in PAPER_SUCCESS]
    print(
        f"Protocol: {protocol['episodes']} training episodes per run, seeds "
        f"{protocol['seeds']}, B = {protocol['num_envs']}, profile `{protocol['profile']}`, "
        f"{protocol['eval_episodes']} evaluation episodes from seed {protocol['eval_seed']}.\n"
    )
    print("**Success rate (%), ours against the paper's Fig. 8**\n")
    print(
        row(
            "task",
            "algorithm",
            "paper (during learning, 150k ep.)",
            "ours during learning (last 10 %)",
            "ours eval, 0.1 m (mean ± std over seeds)",
            "eval at 0.2 m",
            "eval at 0.3 m",
        )
    )
    print(row(*["---"] * 7))
    for task in tasks:
        for algo, cell in results[task].items():
            print(
                row(
                    task,
                    algo_name(algo),
                    PAPER_SUCCESS[task][algo],
                    pct(cell["learning_success_last10pct_mean"]),
                    pm(cell, "success"),
                    pct(cell["success_rate_at_0.2m_mean"]),
                    pct(cell["success_rate_at_0.3m_mean"]),
                )
            )
    print("\n**Details (evaluation, mean over seeds)**\n")
    header = (
        "task",
        "algorithm",
        "coverage (%)",
        "worst-goal distance, median (m)",
        "return",
        "robot-pair contacts",
        "obstacle contacts",
        "train wall (s)",
    )
    print(row(*header))
    print(row(*["---"] * len(header)))

    def detail(task: str, algo: str, cell: dict) -> str:
        return row(
            task,
            algo_name(algo),
            pct(cell["coverage_mean"]),
            f"{cell['worst_goal_distance_median_m_mean']:.2f}",
            f"{cell['return_mean']:.1f}",
            f"{cell['collisions_mean']:.2f}",
            f"{cell['obstacle_hits_mean']:.2f}",
            f"{cell['train_wall_s_mean']:.0f}",
        )

    for task in tasks:
        for algo, cell in results[task].items():
            print(detail(task, algo, cell))
    print("\n**Scripted references on the same evaluation episodes**\n")
    header = ("task", "policy", "success 0.1 m (%)", "coverage (%)", "worst-goal (m)", "return")
    print(row(*header))
    print(row(*["---"] * len(header)))
    for task, policies in results.get("references", {}).items():
        for policy, ref in policies.items():
            print(
                row(
                    task,
                    policy,
                    pct(ref["success_rate"]),
                    pct(ref["coverage"]),
                    f"{ref['worst_goal_distance_median_m']:.2f}",
                    f"{ref['return_mean']:.1f}",
                )
            )
    if "ablations" in results:
        print(f"\n**Ablations ({len(protocol['ablation_seeds'])} seeds each)**\n")
        print(
            row(
                "task",
                "algorithm",
                "success 0.1 m (%)",
                "success 0.3 m (%)",
                "coverage (%)",
                "worst-goal (m)",
                "return",
                "obstacle contacts",
            )
        )
        print(row(*["---"] * 8))
        for task, algos in results["ablations"].items():
            for algo, cell in algos.items():
                print(
                    row(
                        task,
                        algo_name(algo),
                        pm(cell, "success"),
                        pct(cell["success_rate_at_0.3m_mean"]),
                        pct(cell["coverage_mean"]),
                        f"{cell['worst_goal_distance_median_m_mean']:.2f}",
                        f"{cell['return_mean']:.1f}",
                        f"{cell['obstacle_hits_mean']:.2f}",
                    )
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
