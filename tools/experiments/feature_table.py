"""The obstacle-feature table of docs/RESULTS.md, from run dirs made by obstacle_cell.sh (beside it).

    python tools/experiments/feature_table.py RUN_DIR [RUN_DIR ...]

One markdown row per run dir (its eval.json and diagnose.json): the task's features (range
sensing at which levels, abstract moves), success and coverage, the real robots' worst goal,
the top level's plan, level 0's tracking error at every segment end, obstacle contacts and
robot-pair contacts per episode.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from mh_mujoco.task import TaskSpec  # noqa: E402


def row(run_dir: Path) -> str:
    evaluation = json.loads((run_dir / "eval.json").read_text())
    diagnosis = json.loads((run_dir / "diagnose.json").read_text())
    task = TaskSpec.from_dict(json.loads((run_dir / "config.json").read_text())["task"])
    sensing = task.sensing
    rays = f"{sensing.num_rays} at {list(sensing.levels)}" if sensing.enabled else "none"
    cells = [
        task.name,
        rays,
        task.abstract_moves,
        f"{100 * evaluation['success_rate']:.1f} %",
        f"{100 * evaluation['coverage']:.1f} %",
        f"{diagnosis['real_worst_goal']['median_m']:.2f}",
        f"{diagnosis['plan_worst_goal']['median_m']:.2f}",
        f"{diagnosis['tracking_segments']['median_m']:.2f}",
        f"{100 * diagnosis['tracking_segments']['within_radius']:.1f} %",
        f"{diagnosis['obstacle_hits_mean']:.2f}",
        f"{diagnosis['collisions_mean']:.2f}",
    ]
    return "| " + " | ".join(cells) + " |"


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    print(
        "| task | rays | abstract moves | success | coverage | real worst goal (m, median) "
        "| plan worst goal (m) | tracking error (m, median) | segments within 0.1 m "
        "| obstacle hits / ep | robot contacts / ep |"
    )
    print("|" + "---|" * 11)
    for run_dir in sys.argv[1:]:
        print(row(Path(run_dir)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
