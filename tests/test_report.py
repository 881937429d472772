"""The report's headline is generated: docs/RESULTS.md and README.md carry, between their marker
comments, exactly what `python tools/results_tables.py --headline [--short]` prints from the
results files in docs/results/."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "results_tables.py"


def load_tool():
    spec = importlib.util.spec_from_file_location("results_tables", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules["results_tables"] = module  # dataclasses look the module up by name
    spec.loader.exec_module(module)
    return module


GENERATED = re.compile(
    r"<!-- generated: `(?P<command>[^`]+)` -->\n(?P<body>.*?)\n<!-- /generated -->", re.S
)


def generated_blocks(path: Path) -> list[tuple[str, str]]:
    """(command, text) of each block of a document between its generated-text markers."""
    return [(m["command"], m["body"]) for m in GENERATED.finditer(path.read_text())]


def printed(command: str) -> str:
    argv = command.split()
    assert argv[:2] == ["python", "tools/results_tables.py"], command
    done = subprocess.run(
        [sys.executable, *argv[1:]], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return done.stdout.rstrip("\n")


BLOCKS = [
    (document, command)
    for document in ("docs/RESULTS.md", "README.md")
    for command, _ in generated_blocks(ROOT / document)
]


@pytest.mark.parametrize(("document", "command"), BLOCKS)
def test_each_generated_block_is_what_its_command_prints(document, command):
    bodies = [body for named, body in generated_blocks(ROOT / document) if named == command]
    assert bodies == [printed(command)] * len(bodies)


def test_the_headline_opens_the_report_and_the_readme_has_its_short_form():
    report = (ROOT / "docs" / "RESULTS.md").read_text()
    commands = [command for command, _ in generated_blocks(ROOT / "docs" / "RESULTS.md")]
    assert commands[0] == "python tools/results_tables.py --headline"
    headline = report.index("<!-- generated: `python tools/results_tables.py --headline` -->")
    assert report.index("\n## ") < headline < report.index("\n## ", report.index("\n## ") + 1)
    assert [command for command, _ in generated_blocks(ROOT / "README.md")] == [
        "python tools/results_tables.py --headline --short"
    ]
    # README's table stays short: header, rule and one row per arena
    (readme_table,) = [body for _, body in generated_blocks(ROOT / "README.md")]
    assert len(readme_table.splitlines()) <= 10


def test_the_headline_figures_come_from_the_files(tmp_path):
    tool = load_tool()
    rows = tool.headline_table()
    low_mhddpg = next(r for r in rows if r.startswith("| low | MH-DDPG |"))
    assert "93.5 % [89.5, 97.3]" in low_mhddpg and "top_levers_15k.json" in low_mhddpg
    high_mhddpg = next(r for r in rows if r.startswith("| high | MH-DDPG |"))
    assert "85.3 % [81.0, 89.5]" in high_mhddpg

    # a changed file changes its row, and only its row
    copy = tmp_path / "results"
    shutil.copytree(ROOT / "docs" / "results", copy)
    path = copy / "top_levers_15k.json"
    results = json.loads(path.read_text())
    cell = next(iter(results["ablations"]["spread_low_nearest"].values()))
    cell["success_per_seed"] = [0.5, 0.5, 0.5]
    cell["success_mean"] = 0.5
    path.write_text(json.dumps(results))
    changed = tool.headline_table(copy)
    assert [r for r in changed if r not in rows] == [
        low_mhddpg.replace("93.5 % [89.5, 97.3]", "50.0 % [46.0, 54.0]")
    ]


def test_every_headline_entry_names_a_file_that_exists():
    tool = load_tool()
    for entries in tool.HEADLINE.values():
        for entry in entries:
            assert (ROOT / "docs" / "results" / entry.file).is_file(), entry.file
