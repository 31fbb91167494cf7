"""The demo's VQA run and its report's last section (what the full studies found)."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from vqa.demo import (
    CLAIMS_HEADING,
    QUICK,
    STUDIES_HEADING,
    SUMMARY_END,
    SUMMARY_START,
    DemoConfig,
    checkout_results,
    relink,
    studies_section,
    vqa_train_config,
)
from vqa.training.config import DEFAULT_RECIPE, TrainConfig

CLAIMS = f"""{CLAIMS_HEADING}

| claim (paper) | verdict |
|---|---|
| Sparse rewards | **not reproduced on `r1`** ([the study](#the-sparsity-study)) |
| Learned answers | **reproduced** ([the model](vqa_model.md#measured-results)) |
"""


def _docs(root: Path, text: str, figure: bool = True) -> Path:
    """A checkout's docs/results.md holding ``text`` (and the headline figure)."""
    docs = root / "docs"
    (docs / "figures").mkdir(parents=True)
    if figure:
        (docs / "figures" / "headline.png").write_bytes(b"\x89PNG")
    (docs / "vqa_model.md").write_text("# model\n")
    results = docs / "results.md"
    results.write_text(text)
    return results


def _links(markdown: str) -> list[str]:
    return re.findall(r"\]\(([^)\s]+)\)", markdown)


def _target(report_dir: Path, link: str) -> Path:
    return (report_dir / link.partition("#")[0]).resolve()


def test_the_demo_trains_train_vqas_default_recipe(tmp_path: Path) -> None:
    config = DemoConfig()
    assert config.vqa_recipe == DEFAULT_RECIPE == "grounded"
    run = vqa_train_config(config, tmp_path / "d.h5", tmp_path / "vqa")
    expected = TrainConfig(data=str(tmp_path / "d.h5"), out=str(tmp_path / "vqa"))
    expected = expected.with_recipe("grounded").replace(epochs=5, time_limit_s=600.0, seed=0)
    assert run == expected  # the recipe's own epochs; the time limit only a guard
    assert vqa_train_config(dataclasses.replace(config, seed=3), tmp_path, tmp_path).seed == 3


def test_the_quick_demo_shrinks_every_part_of_the_recipe(tmp_path: Path) -> None:
    run = vqa_train_config(QUICK, tmp_path / "d.h5", tmp_path / "vqa")
    model = run.model
    assert model["fusion"] == "relational" and model["position_refine"] == 15  # still the recipe
    sizes = ("cnn_channels", "rnn_dim", "fc_dims", "position_hidden")
    assert [model[k] for k in sizes] == [8, 16, [32], [32]]
    assert run.epochs == 1
    keypoints = dataclasses.replace(QUICK, vqa_recipe="keypoints")
    assert vqa_train_config(keypoints, tmp_path, tmp_path).model["position_hidden"] == []


def test_the_section_is_the_summary_between_the_markers(tmp_path: Path) -> None:
    summary = "![headline](figures/headline.png)\n\n" + CLAIMS
    text = (
        f"# Results\n\nPREAMBLE-XYZ\n\n{SUMMARY_START}\n{summary}{SUMMARY_END}\n\n"
        "## Later\nAFTERWORD-XYZ\n"
    )
    results = _docs(tmp_path / "repo", text)
    report_dir = tmp_path / "repo" / "data" / "demo"
    report_dir.mkdir(parents=True)
    section = studies_section(report_dir, results)
    assert section.startswith(STUDIES_HEADING + "\n")
    assert "not reproduced on `r1`" in section and "**reproduced**" in section
    assert "PREAMBLE-XYZ" not in section and "AFTERWORD-XYZ" not in section
    assert SUMMARY_START not in section
    assert CLAIMS_HEADING in section  # the summary as it stands, headings included
    assert section.count("headline.png") == 1  # the summary's own figure, not a second one
    links = _links(section)
    assert links == [
        "../../docs/figures/headline.png",
        "../../docs/results.md#the-sparsity-study",
        "../../docs/vqa_model.md#measured-results",
        "../../docs/results.md",
    ]
    for link in links:  # every one resolves from the report's folder
        assert _target(report_dir, link).is_file()


def test_without_markers_it_is_the_claims_table_and_the_figure(tmp_path: Path) -> None:
    text = f"# Results\n\nPREAMBLE-XYZ\n\n{CLAIMS}\n## The sparsity study\n\nAFTERWORD-XYZ\n"
    results = _docs(tmp_path / "repo", text)
    report_dir = tmp_path / "elsewhere" / "demo"  # outside the checkout: absolute links
    report_dir.mkdir(parents=True)
    section = studies_section(report_dir, results)
    assert "| Sparse rewards |" in section and "| Learned answers |" in section
    assert "AFTERWORD-XYZ" not in section and "PREAMBLE-XYZ" not in section
    links = _links(section)
    assert links[0] == (results.parent / "figures" / "headline.png").resolve().as_posix()
    assert all(_target(report_dir, link).is_file() for link in links)
    # a half-written summary (no end marker) is no summary: the claims table again
    half = studies_section(report_dir, _docs(tmp_path / "half", f"{SUMMARY_START}\nx\n{CLAIMS}"))
    assert "| Sparse rewards |" in half


def test_without_the_figure_the_section_has_only_the_table(tmp_path: Path) -> None:
    results = _docs(tmp_path / "repo", CLAIMS, figure=False)
    section = studies_section(tmp_path, results)
    assert "headline.png" not in section and "| Sparse rewards |" in section


def test_outside_a_checkout_it_says_where_the_results_are(tmp_path: Path) -> None:
    section = studies_section(tmp_path, None)
    assert section.startswith(STUDIES_HEADING)
    assert "not found next to this installation" in section and "docs/results.md" in section
    empty = studies_section(tmp_path, _docs(tmp_path / "repo", "# Results\n\nnothing yet\n"))
    assert "neither a summary nor the claims table" in empty


def test_relink_keeps_urls_and_absolute_paths() -> None:
    results, report_dir = Path("/r/docs/results.md"), Path("/r/data/demo")
    text = '[u](https://example.org/a.md) [m](mailto:a@b.c) [abs](/x/y.md) [t](vqa.md "title")'
    assert relink(text, results, report_dir) == (
        "[u](https://example.org/a.md) [m](mailto:a@b.c) [abs](/x/y.md) "
        '[t](../../docs/vqa.md "title")'
    )


def test_the_checkout_holds_the_results_page() -> None:
    results = checkout_results()
    assert results is not None and results.name == "results.md"
    assert (results.parent.parent / "vqa" / "demo.py").is_file()


@pytest.mark.parametrize("recipe", ["keypoints", "grounded"])
def test_the_demo_config_takes_any_recipe(recipe: str, tmp_path: Path) -> None:
    run = vqa_train_config(dataclasses.replace(DemoConfig(), vqa_recipe=recipe), tmp_path, tmp_path)
    assert run.model["fusion"] == TrainConfig(data="d", out="o").with_recipe(recipe).model["fusion"]
