"""tools/reproduce.py: refuses bad cells with one line, shows its commands without running them
(--dry-run), stores its own command quoted, resumes without redoing cells, and says which cells it
collected; and no tools/ script imports another."""

from __future__ import annotations

import ast
import importlib.util
import json
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "reproduce.py"


def reproduce(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, cwd=ROOT
    )


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--tasks", "spread_nowhere"], "unknown task 'spread_nowhere'"),
        (["--algos", "ppo"], "unknown algorithm 'ppo'"),
        (["--ablation", "spread_mid_anchor:ppo"], "unknown ablation algorithm"),
        (["--ablation", "nowhere:mhddpg"], "unknown ablation task 'nowhere'"),
        (["--ablation", "spread_low_matched:maddpg:twin"], "FIELD=VALUE pairs"),
        (["--ablation", "spread_low_matched:maddpg:bogus=1"], "Profile has no field 'bogus'"),
        (["--ablation", "spread_low_matched:maddpg:reward.credit=all"], "unknown reward credit"),
        (["--seeds", "0,x"], "--seeds must be comma-separated integers"),
        (["--episodes", "0"], "--episodes must be a positive integer"),
        (["--profile", "fast"], "unknown profile 'fast'; valid: paper, strong"),
        (["--update-every", "0"], "--update-every must be a positive integer"),
        (["--checkpoint-every", "0"], "--checkpoint-every must be a positive integer"),
        (["--bogus"], "unrecognized arguments: --bogus"),
        (["--algos", "--dry-run"], "argument --algos: expected one argument"),
        (["--tasks", "spread_nowhere", "--dry-run"], "unknown task 'spread_nowhere'"),
    ],
)
def test_bad_cells_are_refused(args, expected, tmp_path):
    result = reproduce(*args, "--out", str(tmp_path / "runs"))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert expected in result.stderr
    assert not (tmp_path / "runs").exists()


def load_reproduce():
    """tools/reproduce.py as a module (its parser and stored command, in this process)."""
    spec = importlib.util.spec_from_file_location("reproduce_under_test", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_stored_command_round_trips_through_the_parser():
    """An empty value (`--algos ''`: the ablations alone) survives the stored command line."""
    reproduce_module = load_reproduce()
    argv = [
        "--algos",
        "",
        "--ablation",
        "spread_low_matched:maddpg:twin_critics=False,reward.credit=shared",
        "--seeds",
        "0",
        "--out",
        "runs/with space",
    ]
    stored = reproduce_module.stored_command(argv)
    assert "--algos '' --ablation" in stored
    words = shlex.split(stored)
    assert words[:2] == ["python", "tools/reproduce.py"]
    assert reproduce_module.parse_args(words[2:]) == reproduce_module.parse_args(argv)
    assert reproduce_module.parse_args(words[2:]).algos == []


def fake_cell(run_dir: Path, *, episodes: int | None, checkpoint: bool) -> None:
    """A run dir's files as reproduce reads them: config.json, maybe a checkpoint, maybe an
    eval.json of `episodes` training episodes (200 evaluation episodes)."""
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / "config.json").write_text("{}")
    if checkpoint:
        (run_dir / "checkpoints" / "ckpt_000008.pt").write_bytes(b"")
    if episodes is not None:
        (run_dir / "eval.json").write_text(
            json.dumps({"trained_episodes": episodes, "episodes": 200})
        )


def tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_dry_run_prints_the_commands_and_runs_nothing(tmp_path):
    runs = tmp_path / "runs"
    fake_cell(runs / "spread_low" / "ddpg" / "s0", episodes=8, checkpoint=True)  # done
    fake_cell(runs / "spread_low" / "ddpg" / "s1", episodes=None, checkpoint=True)  # resume
    fake_cell(runs / "spread_low" / "mhddpg" / "s0", episodes=None, checkpoint=False)  # restart
    fake_cell(runs / "spread_low" / "mhddpg" / "s1", episodes=4, checkpoint=True)  # 4 != 8: resume
    before = tree(tmp_path)
    args = ["--tasks", "spread_low", "--algos", "ddpg,mhddpg", "--seeds", "0,1", "--episodes", "8"]
    args += ["--ablation", "spread_low_matched:maddpg:twin_critics=False", "--ablation-seeds", "0"]
    args += ["--out", str(runs), "--results", str(tmp_path / "r.json"), "--plots", str(tmp_path)]
    result = reproduce(*args, "--dry-run")
    assert result.returncode == 0, result.stderr
    assert tree(tmp_path) == before  # nothing written, nothing deleted (the restart cell's dir)
    lines = result.stdout.splitlines()
    commands = [shlex.split(line) for line in lines if not line.startswith("#")]
    assert all(words[0] == "mh-mujoco" for words in commands)
    trains = {words[words.index("--out") + 1]: words for words in commands if words[1] == "train"}
    cell = str(runs / "spread_low" / "{}" / "s{}")
    assert set(trains) == {
        cell.format("ddpg", 1),
        cell.format("mhddpg", 0),
        cell.format("mhddpg", 1),
        str(runs / "spread_low_matched" / "maddpg+twin_critics=False" / "s0"),
    }
    assert "--resume" in trains[cell.format("ddpg", 1)]
    assert "--resume" not in trains[cell.format("mhddpg", 0)]
    assert "--resume" in trains[cell.format("mhddpg", 1)]
    ablation = trains[str(runs / "spread_low_matched" / "maddpg+twin_critics=False" / "s0")]
    assert ablation[:4] == ["mh-mujoco", "train", "spread_low_matched", "--algo"]
    assert ablation[ablation.index("--set") + 1] == "twin_critics=False"
    assert ablation[ablation.index("--episodes") + 1] == "8"
    evals = [words for words in commands if words[1] == "eval" and "--policy" not in words]
    assert sorted(words[2] for words in evals) == sorted(trains)
    assert all(words[words.index("--seed") + 1] == "100000" for words in evals)
    references = {(w[2], w[4]) for w in commands if w[1] == "eval" and "--policy" in w}
    assert references == {
        (task, policy)
        for task in ("spread_low", "spread_low_matched")
        for policy in ("heuristic", "random")
    }
    plots = [words for words in commands if words[1] == "plot"]
    assert [words[-1] for words in plots] == [
        str(tmp_path / "curves_spread_low.png"),
        str(tmp_path / "curves_spread_low_matched.png"),
    ]
    assert "# spread_low ddpg seed 0: done" in result.stdout
    assert "# 5 cells, 4 to run here" in lines[0]


def test_an_ablation_value_may_hold_commas(tmp_path):
    """A field of several names (`task.training_arenas=low,mid`) inside an ablation's
    comma-separated changes: the pieces without '=' belong to the value before them."""
    variant = "spread_low:mhddpg:task.training_arenas=low,mid,twin_critics=False"
    result = reproduce(
        *["--algos", "", "--ablation", variant, "--ablation-seeds", "0"],
        *["--out", str(tmp_path / "runs"), "--dry-run"],
    )
    assert result.returncode == 0, result.stderr
    [train] = [shlex.split(line) for line in result.stdout.splitlines() if " train " in line]
    sets = [train[i + 1] for i, word in enumerate(train) if word == "--set"]
    assert sets == ["task.training_arenas=low,mid", "twin_critics=False"]
    assert not (tmp_path / "runs").exists()


def tools_scripts() -> list[Path]:
    return sorted((ROOT / "tools").rglob("*.py"))


def sys_path_entries(module: ast.Module) -> list[str]:
    """The source of each `sys.path.insert(...)`/`append(...)` entry, a module-level name
    replaced by the expression assigned to it."""
    assigned = {
        target.id: ast.unparse(node.value)
        for node in module.body
        if isinstance(node, ast.Assign)
        for target in node.targets
        if isinstance(target, ast.Name)
    }
    entries = []
    for node in ast.walk(module):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr in ("insert", "append")
            and ast.unparse(node.func.value) == "sys.path"
        ):
            text = ast.unparse(node.args[-1])
            for name, value in assigned.items():
                text = text.replace(f"({name})", f"({value})")
            entries.append(text)
    return entries


def test_no_tools_script_imports_another():
    """tools/ scripts import the package, never each other, nor put a folder other than the
    checkout's root on sys.path: the logic two scripts share lives in mh_mujoco."""
    names = {path.stem for path in tools_scripts()}
    assert {"reproduce", "results_tables"} <= names
    found = []
    for path in tools_scripts():
        where = path.relative_to(ROOT)
        module = ast.parse(path.read_text())
        for node in ast.walk(module):
            if isinstance(node, ast.Import):
                imported = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                imported = ["." * node.level + (node.module or "")]
            else:
                continue
            for name in imported:
                if name.startswith(".") or name.split(".")[0] in names | {"tools"}:
                    found.append(f"{where}:{node.lineno} imports {name}")
        root = f"str(Path(__file__).resolve().parents[{len(where.parents) - 1}])"
        for entry in sys_path_entries(module):
            if entry != root:
                found.append(f"{where} puts {entry} on sys.path (only {root} is allowed)")
    assert found == []


@pytest.mark.slow
def test_tiny_protocol_writes_results_and_resumes(tmp_path):
    args = [
        "--tasks",
        "spread_low",
        "--algos",
        "ddpg",
        "--seeds",
        "0",
        "--episodes",
        "8",
        "--num-envs",
        "4",
        "--eval-episodes",
        "4",
        "--ablation",
        "spread_mid_anchor:mhddpg",
        "--ablation-seeds",
        "0",
        "--out",
        str(tmp_path / "runs"),
        "--results",
        str(tmp_path / "results.json"),
        "--plots",
        str(tmp_path),
    ]
    first = reproduce(*args)
    assert first.returncode == 0, first.stderr
    assert first.stdout.count(" s\n") == 2  # two cells trained and evaluated
    results = json.loads((tmp_path / "results.json").read_text())
    cell = results["spread_low"]["ddpg"]
    assert cell["seeds"] == 1 and cell["episodes"] == 8
    assert 0.0 <= cell["success_mean"] <= 1.0 and cell["success_std"] == 0.0
    assert "success_rate_at_0.2m_mean" in cell
    assert results["ablations"]["spread_mid_anchor"]["mhddpg"]["seeds"] == 1
    assert (tmp_path / "curves_spread_low.png").is_file()
    assert (tmp_path / "curves_spread_mid_anchor.png").is_file()
    # the stored command is this one, quoted; each cell was trained straight by it
    assert results["protocol"]["command"] == shlex.join(["python", "tools/reproduce.py", *args])
    assert "collected" not in results["protocol"] and "collected_cells" not in results["protocol"]
    trained_by = results["protocol"]["trained_by"]
    assert sorted(trained_by) == ["spread_low/ddpg/s0", "spread_mid_anchor/mhddpg/s0"]
    log = (tmp_path / "runs" / "logs" / "spread_low_ddpg_s0.log").read_text()
    [entry] = trained_by["spread_low/ddpg/s0"]
    assert f"$ {entry['command']}\n" in log  # the command the sweep ran, as train recorded it
    assert entry["command"].startswith("mh-mujoco train spread_low --algo ddpg --seed 0")
    assert (entry["from_episodes"], entry["episodes"]) == (0, 8)
    metrics = tmp_path / "runs" / "spread_low" / "ddpg" / "s0" / "metrics.csv"
    before = metrics.read_bytes()

    # a second run trains nothing: it collects the first run's cells, and says so
    second = reproduce(*args)
    assert second.returncode == 0, second.stderr
    assert second.stdout.count(" s\n") == 0  # nothing redone
    assert metrics.read_bytes() == before
    collected = json.loads((tmp_path / "results.json").read_text())
    assert collected["protocol"].pop("collected") is True
    assert collected["protocol"].pop("collected_cells") == sorted(trained_by)
    assert collected == results

    # cells brought from elsewhere, with no logs/ beside them, are summarised and plotted
    shutil.copytree(tmp_path / "runs", tmp_path / "moved", ignore=shutil.ignore_patterns("logs"))
    (tmp_path / "curves_spread_low.png").unlink()
    moved = reproduce(
        *[str(tmp_path / "moved") if a == str(tmp_path / "runs") else a for a in args]
    )
    assert moved.returncode == 0, moved.stderr
    assert moved.stdout.count(" s\n") == 0 and (tmp_path / "curves_spread_low.png").is_file()

    # a cell killed before its first checkpoint (a config.json, nothing to resume) starts over
    run_dir = metrics.parent
    shutil.rmtree(run_dir / "checkpoints")
    (run_dir / "eval.json").unlink()
    third = reproduce(*args)
    assert third.returncode == 0, third.stderr
    assert third.stdout.count(" s\n") == 1
    log = (tmp_path / "runs" / "logs" / "spread_low_ddpg_s0.log").read_text()
    assert [
        line.startswith("$ mh-mujoco train") and "--resume" not in line
        for line in log.splitlines()
        if line.startswith("$ mh-mujoco train")
    ] == [True, True]
    again = json.loads((tmp_path / "results.json").read_text())
    assert again["protocol"]["collected_cells"] == ["spread_mid_anchor/mhddpg/s0"]
    [retrained] = again["protocol"]["trained_by"]["spread_low/ddpg/s0"]  # a fresh run dir
    assert retrained["command"] == entry["command"]
    for table in (again, results):
        del table["spread_low"]["ddpg"]["train_wall_s_mean"]
        del table["protocol"]["trained_by"]
    del again["protocol"]["collected"], again["protocol"]["collected_cells"]
    assert again == results

    # a longer protocol resumes both cells: the file lists both commands of each
    longer = [*args, "--episodes", "16"]
    fourth = reproduce(*longer)
    assert fourth.returncode == 0, fourth.stderr
    assert fourth.stdout.count(" s\n") == 2
    resumed = json.loads((tmp_path / "results.json").read_text())
    assert resumed["protocol"]["collected"] is True
    assert resumed["protocol"]["command"].endswith(" --episodes 16")
    assert resumed["protocol"]["collected_cells"] == sorted(trained_by)
    for name, commands in resumed["protocol"]["trained_by"].items():
        assert [(c["from_episodes"], c["episodes"]) for c in commands] == [(0, 8), (8, 16)], name
        assert "--resume" not in commands[0]["command"].split()
        assert commands[1]["command"].split()[-1] == "--resume"
    assert resumed["spread_low"]["ddpg"]["episodes"] == 16


def stored_reproduce_commands() -> list[tuple[str, str]]:
    """(results file, its protocol.command) of every docs/results/ file made by reproduce.py."""
    found = []
    for path in sorted((ROOT / "docs" / "results").glob("*.json")):
        protocol = json.loads(path.read_text()).get("protocol")
        command = protocol.get("command") if isinstance(protocol, dict) else None
        if isinstance(command, str) and command.startswith("python tools/reproduce.py"):
            found.append((path.name, command))
    return found


def test_every_stored_command_parses_with_dry_run(capsys):
    """What a results file stores is a command that runs: each one, split as a shell would,
    parses and prints its cells with --dry-run."""
    reproduce_module = load_reproduce()
    stored = stored_reproduce_commands()
    assert len(stored) >= 20 and "paper.json" in dict(stored)
    failed = []
    for name, command in stored:
        words = shlex.split(command)
        try:
            code = reproduce_module.main([*words[2:], "--dry-run"])
        except SystemExit as exc:
            code = exc.code
        output = capsys.readouterr()
        if code != 0 or " cells, " not in output.out.splitlines()[0]:
            failed.append(f"{name}: exit {code} {output.err.strip()}")
    assert failed == []


def _train_lines(output: str) -> list[str]:
    """The dry run's train commands without their run-dir paths (--out VALUE)."""
    lines = []
    for line in output.splitlines():
        words = shlex.split(line) if line.startswith("mh-mujoco train") else []
        if words:
            at = words.index("--out")
            lines.append(shlex.join(words[:at] + words[at + 2 :]))
    return lines


@pytest.mark.parametrize("name", ["low_nearest", "mid_nearest_path", "high_nearest_path"])
def test_a_recipe_sweeps_the_cells_of_its_results_file(name, capsys):
    """`--recipe NAME` runs the training commands of the sweep that made its results file (the
    independent record), and records itself; an unknown name is one error line."""
    from mh_mujoco.learn.recipes import get_recipe

    reproduce_module = load_reproduce()
    recipe = get_recipe(name)
    stored = json.loads((ROOT / recipe.results).read_text())["protocol"]["command"]
    assert reproduce_module.main([*shlex.split(stored)[2:], "--dry-run"]) == 0
    expected = _train_lines(capsys.readouterr().out)
    assert reproduce_module.main(["--recipe", name, "--dry-run"]) == 0
    output = capsys.readouterr().out
    assert _train_lines(output) == expected and len(expected) == len(recipe.seeds)
    assert f"runs/recipes/{name}" in output.splitlines()[0]
    with pytest.raises(SystemExit) as exc:
        reproduce_module.main(["--recipe", "no_such_recipe", "--dry-run"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "known recipes: low_nearest" in err[0]


def test_batch_seeds_trains_each_variants_seeds_in_one_process(tmp_path):
    """--batch-seeds: one `train --seeds` per task and variant into the cells' own run dirs;
    a unit whose cells are in different states runs them alone (dry run), and a tiny sweep
    trains two seeds together, evaluates both and writes their results."""
    runs = tmp_path / "runs"
    fake_cell(runs / "spread_low" / "ddpg" / "s1", episodes=None, checkpoint=True)  # resume
    args = ["--tasks", "spread_low", "--algos", "ddpg,maddpg", "--seeds", "0,1"]
    args += ["--episodes", "8", "--num-envs", "4", "--eval-episodes", "4", "--batch-seeds"]
    args += ["--out", str(runs), "--results", str(tmp_path / "r.json"), "--plots", str(tmp_path)]
    dry = reproduce(*args, "--dry-run")
    assert dry.returncode == 0, dry.stderr
    trains = [shlex.split(line) for line in dry.stdout.splitlines() if " train " in line]
    batched = [words for words in trains if "--seeds" in words]
    assert len(batched) == 1 and batched[0][batched[0].index("--seeds") + 1] == "0,1"
    assert batched[0][batched[0].index("--out") + 1] == str(runs / "spread_low" / "maddpg")
    alone = sorted(words[words.index("--out") + 1] for words in trains if "--seed" in words)
    assert alone == [str(runs / "spread_low" / "ddpg" / f"s{seed}") for seed in (0, 1)]
    shutil.rmtree(runs)
    args[args.index("ddpg,maddpg")] = "maddpg"
    result = reproduce(*args)
    assert result.returncode == 0, result.stderr
    assert result.stdout.count(" s\n") == 2  # both cells reported
    cell = json.loads((tmp_path / "r.json").read_text())["spread_low"]["maddpg"]
    assert cell["seeds"] == 2 and cell["episodes"] == 8
    for seed in (0, 1):
        config = json.loads(
            (runs / "spread_low" / "maddpg" / f"s{seed}" / "config.json").read_text()
        )
        assert config["seed"] == seed and config["seeds_batched"] == [0, 1]


def test_batch_seeds_is_refused_with_ray(tmp_path):
    result = reproduce("--batch-seeds", "--ray", "--out", str(tmp_path / "runs"), "--dry-run")
    assert result.returncode == 2 and "--batch-seeds trains on this machine" in result.stderr
