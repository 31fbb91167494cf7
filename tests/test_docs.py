"""The README stays current: its findings come first and link the results page, its status
cells are short, every ``ane`` subcommand's purpose is its ``--help`` line, its Layout names
every package and module, and the docstrings that list modules list them all."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import curiosity.experiments
from curiosity.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def section(title: str) -> str:
    """The README's ``## title`` section, without its heading."""
    start = README.index(f"## {title}\n")
    end = README.find("\n## ", start + 1)
    return README[start : end if end != -1 else len(README)].split("\n", 1)[1]


def subcommands() -> dict[str, str]:
    """Every ``ane`` subcommand and its one-line help."""
    parser = build_parser()
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    (sub,) = actions
    return {choice.dest: str(choice.help) for choice in sub._choices_actions}


def test_the_findings_and_the_figure_follow_the_two_commands() -> None:
    commands = README.index("make test   #")
    found = README.index("## What it found")
    assert commands < found and "## " not in README[commands:found]
    findings = section("What it found")
    items = re.findall(r"^\d+\. (.+)$", findings, flags=re.M)
    assert 1 <= len(items) <= 6
    page = (ROOT / "docs" / "results.md").read_text()
    for item in items:
        assert item.count(". ") == 0 and item.endswith(")."), item  # one sentence
        anchors = re.findall(r"\(docs/results\.md#([\w-]+)\)", item)
        assert anchors, item
        assert all(f'<a id="{a}"></a>' in page for a in anchors), item
    assert "](docs/figures/headline.png)" in findings
    assert (ROOT / "docs" / "figures" / "headline.png").is_file()


def test_status_cells_are_short() -> None:
    rows = [
        r for r in section("What is here").splitlines() if r.startswith("| ") and "---" not in r
    ]
    assert len(rows) > 3
    for row in rows[1:]:
        status = row.rstrip(" |").rsplit(" | ", 1)[1]
        assert len(status.split()) <= 30, status


def test_every_subcommand_is_listed_with_its_help_line() -> None:
    listed = {}
    for row in README.splitlines():
        match = re.match(r"^\| `ane ([\w-]+)` \| ([^|]+) \|", row)
        if match:
            listed[match.group(1)] = match.group(2).strip()
    assert listed == subcommands()


def test_the_layout_names_every_package_and_module() -> None:
    layout = section("Layout")
    named = set(re.findall(r"`([\w./-]+)`", layout))
    missing = []
    for package in ("curiosity", "vqa"):
        for folder in sorted((ROOT / package).rglob("__init__.py")):
            rel = folder.parent.relative_to(ROOT / package)
            if rel.parts and f"{rel.parts[-1]}/" not in named:
                missing.append(f"{package}/{rel.as_posix()}/")
    modules = [
        ROOT / "curiosity",
        ROOT / "curiosity" / "experiments",
        ROOT / "curiosity" / "training",
        ROOT / "vqa",
        ROOT / "vqa" / "model",
        ROOT / "vqa" / "training",
        ROOT / "vqa" / "evaluation",
    ]
    for folder in modules:
        for module in sorted(folder.glob("*.py")):
            if module.stem not in ("__init__", "__main__") and module.stem not in named:
                if f"{module.stem}.py" not in named:
                    missing.append(module.relative_to(ROOT).as_posix())
    assert not missing, f"README's Layout does not name: {missing}"


def test_the_experiments_docstring_lists_every_module() -> None:
    doc = curiosity.experiments.__doc__ or ""
    folder = Path(curiosity.experiments.__file__).parent
    modules = sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
    missing = [m for m in modules if f"curiosity.experiments.{m}`" not in doc]
    assert not missing, missing


def test_the_scripts_readme_lists_every_grid() -> None:
    text = (ROOT / "scripts" / "README.md").read_text()
    grids = sorted(p.name for p in (ROOT / "scripts" / "grids").glob("*.json"))
    assert len(grids) >= 5
    assert [g for g in grids if f"`{g}`" not in text] == []
