"""docs/results.md's summary cannot drift from the committed CSVs: every number in it is one a
fresh ``ane report`` of the studies its rows cite prints, the committed reports are what the
code writes from the committed files, and the headline figure's numbers are the study's."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pytest

from curiosity.cli import main
from curiosity.errors import CommandError
from curiosity.experiments import results
from curiosity.experiments.headline import PANELS, _seeds, headline_data, headline_markdown
from curiosity.experiments.naming import parse_improvement
from curiosity.experiments.records import completed, setting_of
from curiosity.experiments.report import ReportOptions, make_report

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
PAGE = ROOT / "docs" / "results.md"
START, END = "<!-- summary:start -->", "<!-- summary:end -->"
NUMBER = re.compile(r"(?<![\w.])\d[\d,]*\.\d+")
CROSS = {"density": (["density", "sparsity"], "method=ane,questions_per_step=8")}
"""A study's cross-study report that its section quotes (``ane report A B --improvement``)."""


def summary() -> str:
    """The summary block of docs/results.md, markers excluded."""
    text = PAGE.read_text()
    assert text.count(START) == 1 and text.count(END) == 1
    return text[text.index(START) + len(START) : text.index(END)]


def numbers(text: str) -> set[str]:
    """The decimal numbers of a text, as written."""
    return set(NUMBER.findall(text))


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Each committed study's report, rewritten from its CSVs (``ane report docs/results``),
    the cross-study reports and the headline's table: name -> Markdown."""
    out = tmp_path_factory.mktemp("fresh")
    studies = sorted(p.name for p in RESULTS.iterdir() if results.is_results_dir(p))
    reports = {}
    cwd = Path.cwd()
    try:  # as the committed reports were written: from the checkout, with relative paths
        os.chdir(ROOT)
        for name in studies:
            reports[name] = make_report(Path("docs/results") / name, out / name)["markdown"]
        for name, (dirs, compare) in CROSS.items():
            paths: list[str | Path] = [Path("docs/results") / d for d in dirs]
            cross = make_report(
                paths,
                out / f"{name}-cross",
                options=ReportOptions(improvement=parse_improvement(compare)),
            )
            reports[f"{name}-cross"] = cross["markdown"]
    finally:
        os.chdir(cwd)
    reports["headline"] = headline_markdown(headline_data(RESULTS))
    return reports


def test_the_summary_fits_one_screen_and_links_its_studies() -> None:
    text = summary()
    lines = text.strip("\n").splitlines()
    assert len(lines) <= 60
    assert "](figures/headline.png)" in text and (ROOT / "docs/figures/headline.png").is_file()
    page = PAGE.read_text()
    rows = [line for line in lines if line.startswith("| ") and not line.startswith("| claim")]
    assert len(rows) >= 6
    for row in rows:
        verdict = row.split(" | ", 1)[1]
        words = re.sub(r"\(\[[^\]]*\]\(#[^)]*\)\)", "", verdict).split()
        assert len(words) <= 45, row
        cited = re.findall(r"\]\(#study-([\w-]+)\)", verdict)
        assert cited, f"a verdict that links no study: {row}"
        for study in cited:
            assert f'<a id="study-{study}"></a>' in page
            assert results.is_results_dir(RESULTS / study)
    for anchor in re.findall(r"\]\(#([\w-]+)\)", text):
        if not anchor.startswith("study-"):
            heading = anchor.replace("-", " ")
            assert any(
                re.sub(r"[^\w ]", "", h.lower()).strip() == heading
                for h in re.findall(r"^## (.+)$", page, flags=re.M)
            ), anchor


@pytest.mark.slow
def test_every_number_of_the_summary_is_a_fresh_reports(fresh: dict[str, str]) -> None:
    for line in summary().splitlines():
        written = numbers(line)
        if not written:
            continue
        if line.startswith("| "):  # a claim: the reports of the studies it cites
            cited = re.findall(r"\]\(#study-([\w-]+)\)", line)
            sources = [fresh[s] for s in cited] + [fresh[f"{s}-cross"] for s in cited if s in CROSS]
        else:  # the headline's caption
            sources = [fresh["headline"], *(fresh[p.study] for p in PANELS)]
        reported = set().union(*(numbers(s) for s in sources))
        assert written <= reported, f"not in the reports: {sorted(written - reported)}: {line}"


@pytest.mark.slow
def test_the_committed_reports_are_what_the_committed_files_give(fresh: dict[str, str]) -> None:
    for name, markdown in fresh.items():
        committed = RESULTS / name / "report" / "summary.md"
        if committed.is_file():
            assert committed.read_text() == markdown, (
                f"{committed} is stale: ane report docs/results"
            )


def test_the_headline_has_the_studys_numbers() -> None:
    data = headline_data(RESULTS)
    assert [(p["study"], p["setting"]) for p in data["panels"]] == [
        ("confirm", "ordering"),
        ("sparsity-long", "ordering/r1"),
    ]
    for panel, spec in zip(data["panels"], PANELS, strict=True):
        study = results.read_results(RESULTS / panel["study"])[0]
        assert panel["steps"] == study["steps"] == 1_000_000
        assert set(panel["reference"]) == {"random", "greedy"}
        report = RESULTS / panel["study"] / "report" / "report.json"
        groups = json.loads(report.read_text())["groups"]
        for m, method in zip(panel["methods"], spec.methods, strict=True):
            (group,) = (
                g
                for g in groups
                if setting_of(g["config"]) == panel["setting"]
                and all(completed(g["config"]).get(k) == v for k, v in method.fields)
            )
            final = group["scores"]["final_success"]
            assert m["values"] == final["values"] and m["seeds"] == group["seeds"]
            assert m["iqm"] == pytest.approx(final["iqm"]) and m["ci"] == final["ci"]
            assert m["seed_set"] == group["seed_set"]
            assert m["solved"] == sum(v > 0.5 for v in final["values"])
            assert m["n_held_out"] == sum(s >= 5 for s in group["seeds"])
    confirm, r1 = data["panels"]
    assert [m["name"] for m in confirm["methods"]][-1] == "AnE, n = 8"
    assert {m["method"]: m["solved"] for m in r1["methods"]} == {
        "ppo": 5,
        "icm": 5,
        "rnd": 5,
        "ane": 3,
    }
    ane = {m["method"]: m for m in confirm["methods"]}["ane"]
    assert (ane["solved"], ane["solved_held_out"], ane["n_held_out"]) == (3, 1, 10)


def test_a_panel_title_says_how_many_seeds_its_methods_have() -> None:
    five, fifteen = ({"values": [0.0] * n, "seed_set": "pooled"} for n in (5, 15))
    assert _seeds({"methods": [fifteen, fifteen]}) == "15 pooled seeds per method"
    assert _seeds({"methods": [fifteen, five]}) == "5-15 seeds per method"


def test_the_headline_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "results"
    for panel in PANELS:
        shutil.copytree(
            RESULTS / panel.study, root / panel.study, ignore=shutil.ignore_patterns("report")
        )
    shutil.copy(RESULTS / "reference.csv", root / "reference.csv")
    png = tmp_path / "figures" / "headline.png"
    assert main(["report", str(root), "--headline", str(png), "--resamples", "200"]) == 0
    assert png.stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "# Headline: final success" in out and "| confirm | ordering | AnE, n = 8 |" in out
    assert main(["report", str(root / "confirm"), "--headline", str(png)]) == 2  # one: refused
    shutil.rmtree(root / "confirm")
    shutil.copytree(root / "sparsity-long", root / "confirm")  # a study without n = 8
    with pytest.raises(CommandError, match="has no AnE, n = 8 run on ordering"):
        headline_data(root)
    shutil.rmtree(root / "confirm")
    (root / "other").mkdir()
    shutil.copy(RESULTS / "pixels" / "runs.csv", root / "other" / "runs.csv")
    shutil.copy(RESULTS / "pixels" / "curves.csv", root / "other" / "curves.csv")
    with pytest.raises(CommandError, match="needs the confirm results"):
        headline_data(root)


@pytest.mark.slow
def test_every_number_of_the_readmes_findings_is_a_fresh_reports(fresh: dict[str, str]) -> None:
    readme = (ROOT / "README.md").read_text()
    found = readme[readme.index("## What it found") : readme.index("## What is here")]
    checked = 0
    for line in re.findall(r"^\d+\. .+$", found, flags=re.M):
        cited = re.findall(r"\(docs/results\.md#study-([\w-]+)\)", line)
        assert cited, line
        sources = [fresh[s] for s in cited] + [fresh[f"{s}-cross"] for s in cited if s in CROSS]
        written = numbers(line)
        reported = set().union(*(numbers(s) for s in sources))
        assert written <= reported, f"not in the reports: {sorted(written - reported)}: {line}"
        checked += len(written)
    assert checked >= 3
