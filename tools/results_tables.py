"""Markdown tables of docs/results.json (written by tools/reproduce.py), for docs/RESULTS.md.

    python tools/results_tables.py [docs/results.json]

Prints the paper comparison, the detail table, the scripted references and the ablations.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

PAPER_SUCCESS = {  # Fig. 8, average success during learning (%), 150,000 episodes
    "spread_low": {"ddpg": "fails", "maddpg": "74.18", "mhddpg": "82.15"},
    "spread_mid": {"ddpg": "fails", "maddpg": "56.08", "mhddpg": "73.18"},
    "spread_high": {"ddpg": "fails", "maddpg": "44.18", "mhddpg": "72.99"},
}
ALGO_NAMES = {"ddpg": "DDPG", "maddpg": "MADDPG", "mhddpg": "MH-DDPG"}


def pct(value: float) -> str:
    return f"{100 * value:.1f}"


def pm(cell: dict, key: str) -> str:
    return f"{pct(cell[key + '_mean'])} ± {pct(cell[key + '_std'])}"


def row(*cells: str) -> str:
    return "| " + " | ".join(cells) + " |"


def main() -> int:
    path = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/results.json")
    results = json.loads(path.read_text())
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
                    ALGO_NAMES[algo],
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
            ALGO_NAMES[algo],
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
                        ALGO_NAMES[algo],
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
