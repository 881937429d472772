"""docs/LEADERBOARD.md from the leaderboard file: the suite, the aggregates, the profile plot and
one table per task (`python tools/leaderboard.py render`).

The page's text between the markers `<!-- generated: ... -->` and `<!-- /generated -->` is the
generator's; what is above and below them is kept as written. Aggregates are
`mh_mujoco.aggregate`'s (IQM and mean of success at 0.1 m, 95 % stratified bootstrap intervals).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from mh_mujoco import aggregate
from mh_mujoco.leaderboard import (
    BENCHMARL_TUNED,
    TUNED_SUFFIX,
    aggregate_task_sets,
    aggregated_scores,
    on_protocol,
    profile_scores,
)
from mh_mujoco.suite import EVAL_EPISODES, SCORE, SUITE, SUITE_NAME, SUITE_VERSION

START = "<!-- generated: `python tools/leaderboard.py render` -->"
END = "<!-- /generated -->"
HEADER = """# Leaderboard

The benchmark's standard tasks, one budget per task for every algorithm, and every row scored on
the same 200 fixed episodes by the project's own evaluation (`mh-mujoco suite` lists the suite,
`mh_mujoco/suite.py` says why these budgets). How to add a row: `python tools/leaderboard.py
score --help` (an outside policy as a callable on PettingZoo observations, `mh_mujoco/scoring.py`);
the file's format: docs/FORMATS.md, "Leaderboard file".
"""
TAUS = np.linspace(0.0, 1.0, 101)


def percent(value: float) -> str:
    return f"{100 * value:.1f}"


def suite_section() -> list[str]:
    from mh_mujoco.suite import eval_protocol

    protocol = eval_protocol()
    lines = [
        f"## The suite: {SUITE_NAME} version {SUITE_VERSION}",
        "",
        "| task | arena | kind | budget (env frames) | training episodes |",
        "| --- | --- | --- | --- | --- |",
    ]
    for entry in SUITE:
        lines.append(
            f"| `{entry.task}` | {entry.arena} | {entry.kind} | {entry.frames:,} | "
            f"{entry.episodes():,} |"
        )
    radii = ", ".join(f"{radius} m" for radius in protocol["success_radii_m"])
    lines += [
        "",
        f"Evaluation: the deterministic policy on {protocol['episodes']} episodes, reset seeds from "
        f"{protocol['seed']} in rounds of {protocol['round_envs']} environments; success at "
        f"{radii} (every goal with a robot centre within the radius at the last real step); "
        "coverage; the median worst-goal distance; robot and obstacle contacts per episode. "
        "The score is success at 0.1 m.",
    ]
    return lines


def aggregate_section(board: dict, figure: str | None) -> list[str]:
    task_sets = aggregate_task_sets(board)
    lines = ["## Aggregates", ""]
    if not any(aggregated_scores(board, tasks)[0] for tasks in task_sets):
        return lines + ["No algorithm has an on-protocol cell on every task of a set yet.", ""]
    lines += [
        "Success at 0.1 m (%) of every run (seed) on every task of a set: the interquartile "
        "mean (IQM) and the mean over tasks, with 95 % stratified bootstrap intervals "
        f"({aggregate.INTERVAL_REPS:,} replicates, seed {aggregate.BOOTSTRAP_SEED}; "
        "`mh_mujoco/aggregate.py`, rliable's definitions). Rows are compared only on tasks they "
        "all ran: one table per set of tasks on which a trained row has its on-protocol cells "
        "(the suite's budget and episodes, BenchMARL's published configuration), the set that "
        "compares the most cells first. A row of one run per task (a scripted reference) has no "
        "spread over seeds to resample: its interval is a point.",
        "",
    ]
    for tasks in task_sets:
        lines += aggregate_table(board, tasks)
    if figure is not None:
        lines += [
            "Performance profile over the first set's tasks: the fraction of runs whose success "
            "at 0.1 m is above each threshold, with its 95 % stratified bootstrap band "
            f"({aggregate.PROFILE_REPS:,} replicates).",
            "",
            f"![performance profile]({figure})",
            "",
        ]
    return lines


def aggregate_table(board: dict, tasks: list[str]) -> list[str]:
    scores, lacking = aggregated_scores(board, tasks)
    names = ", ".join(f"`{task}`" for task in tasks)
    lines = [
        f"### Over {len(tasks)} task{'s' if len(tasks) != 1 else ''}: {names}",
        "",
        "| algorithm | tasks | runs | IQM [95 % CI] | mean [95 % CI] |",
        "| --- | --- | --- | --- | --- |",
    ]
    rows = [
        (algo, aggregate.interval_estimates(task_scores)) for algo, task_scores in scores.items()
    ]
    for algo, row in sorted(rows, key=lambda item: (-item[1]["iqm"], item[0])):
        lines.append(
            f"| {algo} | {row['tasks']} | {row['runs']} | {percent(row['iqm'])} "
            f"[{percent(row['iqm_low'])}, {percent(row['iqm_high'])}] | {percent(row['mean'])} "
            f"[{percent(row['mean_low'])}, {percent(row['mean_high'])}] |"
        )
    if lacking:
        lines += ["", "Not aggregated here (no on-protocol cell on each of these tasks):"]
        lines += [f"- {algo}: {', '.join(missing)}" for algo, missing in lacking.items()]
    return lines + [""]


def task_section(task: str, arena: str, kind: str, frames: int, cells: dict) -> list[str]:
    lines = [
        f"### `{task}` ({arena}, {kind}; {frames:,} frames)",
        "",
        "| algorithm | source | seeds | frames | success 0.1 / 0.2 / 0.3 m (%) | per seed at 0.1 m | "
        "coverage (%) | worst-goal (m) | robot / obstacle contacts | train s per run |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    ordered = sorted(cells.items(), key=lambda item: (-item[1]["mean"][SCORE], item[0]))
    off = False
    for algo, cell in ordered:
        mean = cell["mean"]
        mark = "" if on_protocol(task, cell) else " *"
        off = off or bool(mark)
        budget = "-" if cell["frames"] is None else f"{cell['frames']:,}"
        per_seed = ", ".join(percent(value) for value in cell["per_seed"][SCORE])
        success = " / ".join(percent(mean[f"success_rate_at_{r}m"]) for r in ("0.1", "0.2", "0.3"))
        lines.append(
            f"| {algo}{mark} | {cell['source']} | {cell['seeds']} | {budget} | {success} | "
            f"{per_seed} | {percent(mean['coverage'])} | "
            f"{mean['worst_goal_distance_median_m']:.2f} | {mean['collisions_mean']:.2f} / "
            f"{mean['obstacle_hits_mean']:.2f} | {train_seconds(cell)} |"
        )
    if off:
        lines += [
            "",
            f"\\* off the protocol (another budget, fewer than {EVAL_EPISODES} evaluation "
            "episodes, or a BenchMARL configuration changed from its published one): shown, not "
            "aggregated.",
        ]
    collected = [(algo, cell) for algo, cell in ordered if cell["source"] == "collected"]
    if collected:
        lines += [
            "",
            "Collected (`python tools/leaderboard.py collect`; the cell's `collected_from`):",
        ]
        lines += [provenance(algo, cell["collected_from"]) for algo, cell in collected]
    return lines + [""]


def provenance(algo: str, source: dict) -> str:
    """One list item: where a collected cell came from, as its `collected_from` says."""
    item = (
        f"- {algo}: `{source['variant']}` of {source['file']} ({source['section']}, seeds "
        f"{', '.join(str(seed) for seed in source['seeds'])}); "
        f"{len(source['checked_commands'])} of its {len(source['training_commands'])} stored "
        "training commands checked to train this method on this task. "
    )
    if source["collected"]:
        item += f"That file says its runs were collected: {source.get('collected_how', 'how not stated')}"
    else:
        item += "That file's command trained its runs straight."
    for policy, figures in source["references_differ"].items():
        differs = ", ".join(
            f"{name} {ours:.4g} there, {theirs:.4g} here"
            for name, (ours, theirs) in figures.items()
        )
        item += f" Its {policy} reference on the same episodes differs from this leaderboard's: {differs}."
    return item


def train_seconds(cell: dict) -> str:
    """A cell's training wall seconds per run for its table: "-" for a scripted reference (no
    training), "unknown" where the cell does not record them."""
    if cell["source"] == "reference":
        return "-"
    seconds = cell.get("train_wall_s_mean")
    return "unknown" if seconds is None else f"{seconds:,.0f}"


def tuned_section(board: dict) -> list[str]:
    """What each documented tuned configuration on the board changes, and why (none: no
    section)."""
    rows = {
        algo
        for task in SUITE
        for algo in board.get(task.task, {})
        if algo.startswith("benchmarl/") and algo.endswith(TUNED_SUFFIX)
    }
    if not rows:
        return []
    lines = [
        "## Tuned configurations",
        "",
        "Each of BenchMARL's algorithms runs its published configuration, and at most one "
        "documented tuned one (`BENCHMARL_TUNED` in mh_mujoco/leaderboard.py), which is "
        "aggregated as its own row:",
        "",
    ]
    for algo in sorted(rows):
        tuned = BENCHMARL_TUNED[algo.removeprefix("benchmarl/").removesuffix(TUNED_SUFFIX)]
        changes = " ".join(f"`{item}`" for item in tuned.overrides)
        lines.append(f"- {algo}: the published configuration with {changes}; {tuned.why}.")
    return lines + [""]


def cost_section(board: dict) -> list[str]:
    """The total training wall time and each cell's, from the cells' `train_wall_s_mean`."""
    known: list[tuple] = []
    unknown: list[tuple] = []
    for entry in SUITE:
        for algo, cell in board.get(entry.task, {}).items():
            if cell["source"] == "reference":
                continue
            seconds = cell.get("train_wall_s_mean")
            (unknown if seconds is None else known).append((entry.task, algo, cell, seconds))
    lines = [
        "## Cost",
        "",
        "Training wall seconds per run are each run's metrics.csv last `wall_s` (training only: "
        "no evaluation; a resumed run counts the time of every leg up to its last checkpoint; "
        "a BenchMARL run's is its checkpoint's `total_time`, BenchMARL's iterations with its own "
        "evaluations), "
        "averaged over a cell's seeds (`train_wall_s_mean`). The total adds up every run; runs "
        "that ran side by side overlapped, so it exceeds the elapsed time. The scripted "
        "references train nothing, and no cell records its evaluation time.",
        "",
    ]
    if not known and not unknown:
        return lines + [
            "No cell trains yet: the leaderboard holds the scripted references alone.",
            "",
        ]
    runs = sum(cell["seeds"] for _, _, cell, _ in known)
    total = sum(seconds * cell["seeds"] for _, _, cell, seconds in known)
    lines += [
        f"Training wall time in total: {total:,.0f} s ({total / 3600:.1f} h) over {runs} runs in "
        f"{len(known)} cells.",
        "",
        "| task | algorithm | source | runs | train s per run | train s, all runs |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for task, algo, cell, seconds in known:
        lines.append(
            f"| `{task}` | {algo} | {cell['source']} | {cell['seeds']} | {seconds:,.0f} | "
            f"{seconds * cell['seeds']:,.0f} |"
        )
    if unknown:
        cells = ", ".join(f"{task} / {algo} ({cell['source']})" for task, algo, cell, _ in unknown)
        lines += ["", f"Unknown (the cell records no training time): {cells}."]
    return lines + [""]


def generated_text(board: dict, figure: str | None) -> str:
    """The page's generated part, markers included."""
    lines = [START, "", *suite_section(), "", *aggregate_section(board, figure)]
    lines += tuned_section(board)
    lines += [*cost_section(board), "## Per task", ""]
    empty = []
    for entry in SUITE:
        if board.get(entry.task):
            lines += task_section(
                entry.task, entry.arena, entry.kind, entry.frames, board[entry.task]
            )
        else:
            empty.append(f"`{entry.task}`")
    if empty:
        lines += [f"No cell yet: {', '.join(empty)}.", ""]
    return "\n".join([*lines, END]) + "\n"


def page(board: dict, out: Path, figure: Path | None) -> str:
    """The whole page at `out`: its hand-written parts kept (HEADER for a new page), the
    generated part anew; `figure` is linked relative to the page."""
    link = None if figure is None else Path(os.path.relpath(figure, Path(out).parent)).as_posix()
    before, after = HEADER + "\n", ""
    if Path(out).is_file():
        text = Path(out).read_text()
        if START in text and END in text:
            before = text[: text.index(START)]
            after = text[text.index(END) + len(END) :].lstrip("\n")
    return before + generated_text(board, link) + ("\n" + after if after else "")


def plot_profile(board: dict, path: Path) -> bool:
    """The performance profile of the aggregated algorithms into `path` (PNG); False (nothing
    written) when none is aggregated."""
    tasks, scores = profile_scores(board)
    if not scores:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.0, 4.0), dpi=120)
    for algo, task_scores in scores.items():
        profile, low, high = aggregate.performance_profile(task_scores, TAUS)
        (line,) = axes.plot(100 * TAUS, profile, label=algo)
        axes.fill_between(100 * TAUS, low, high, color=line.get_color(), alpha=0.2)
    axes.set_xlabel("success at 0.1 m, threshold tau (%)")
    axes.set_ylabel("fraction of runs with score > tau")
    axes.set_ylim(0, 1.02)
    axes.set_title(
        f"{len(tasks)} task{'s' if len(tasks) != 1 else ''}: {', '.join(tasks)}", fontsize=8
    )
    axes.grid(alpha=0.3)
    axes.legend(fontsize=8)
    figure.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, metadata={"Software": None})
    plt.close(figure)
    return True
