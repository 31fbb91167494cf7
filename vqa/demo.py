"""The end-to-end demo (``ane demo``, ``make demo``): every stage of the pipeline, for real.

1. generate a small one-hop VQA dataset from environment episodes;
2. train the VQA model (the default recipe of ``ane train-vqa``, ``grounded``;
   docs/vqa_model.md) on it and evaluate it (accuracy, flip detection);
3. train PPO on the dense goal task with Ask & Explore on ground-truth answers, Ask & Explore on
   the learned model's answers, and plain PPO, for a short budget;
4. evaluate the three policies on fresh seeds;
5. write a report: learning curves (PNG), a table (Markdown), the VQA metrics, what this small
   run can and cannot show, and last what the full studies found (docs/results.md of the
   checkout, not this run).

The default takes about 10 minutes on a 2-core CPU; ``quick=True`` runs every stage at a
toy size in well under a minute (what CI runs).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from vqa.training.config import DEFAULT_RECIPE

if TYPE_CHECKING:
    from curiosity.training.config import TrainConfig as AgentConfig
    from vqa.training.config import TrainConfig as VQATrainConfig

log = logging.getLogger("ane.demo")

RUNS: tuple[tuple[str, Literal["ane", "ppo"], str], ...] = (
    ("ane-oracle", "ane", "oracle"),
    ("ane-vqa", "ane", "vqa"),
    ("ppo", "ppo", "oracle"),
)


@dataclass(frozen=True)
class DemoConfig:
    """Sizes of the demo.

    Attributes:
        out: Output folder (everything the demo writes goes here).
        frames: Frames of the VQA dataset.
        vqa_recipe: The VQA training recipe (:data:`vqa.training.config.RECIPES`):
            :data:`~vqa.training.config.DEFAULT_RECIPE`, the default of ``ane train-vqa``
            (``grounded``), so the learned answers are the project's best.
        vqa_epochs: Epochs of VQA training (the cosine schedule's length; the run ends by
            them, so a demo run is reproducible: same seed, same model).
        vqa_time_limit_s: A guard on VQA training's wall time, well above what the epochs
            take on the 2-core development VM; only a much slower machine reaches it (the
            model is then the best one up to that point, and no longer fixed by the seed).
        rl_steps: Environment steps of each of the three agents.
        envs: Parallel environments of each agent.
        n_steps: PPO rollout length.
        eval_episodes: Evaluation episodes per agent.
        seed: The one seed.
        tiny_models: Use toy-sized networks (the quick demo).
    """

    out: str = "data/demo"
    frames: int = 12_000
    vqa_recipe: str = DEFAULT_RECIPE
    vqa_epochs: int = 5
    vqa_time_limit_s: float = 600.0
    rl_steps: int = 12_288
    envs: int = 8
    n_steps: int = 128
    eval_episodes: int = 20
    seed: int = 0
    tiny_models: bool = False


QUICK = DemoConfig(
    frames=240,
    vqa_epochs=1,
    vqa_time_limit_s=60.0,
    rl_steps=64,
    envs=2,
    n_steps=16,
    eval_episodes=2,
    tiny_models=True,
)

_TINY_VQA: dict[str, Any] = {
    "cnn_channels": 8,
    "keypoints": 6,
    "wordvec_dim": 16,
    "rnn_dim": 16,
    "fc_dims": (32,),
}
"""Toy sizes of the VQA model's parts (the quick demo; a position MLP gets one layer of 32)."""


def vqa_train_config(config: DemoConfig, data: Path, out: Path) -> VQATrainConfig:
    """The demo's VQA training run: ``config.vqa_recipe`` (toy-sized parts with
    ``tiny_models``) with the demo's epochs, time guard and seed.

    Args:
        config: The demo.
        data: Its dataset file.
        out: The VQA run folder.
    """
    from vqa.training.config import TrainConfig

    train = TrainConfig(data=str(data), out=str(out)).with_recipe(config.vqa_recipe)
    if config.tiny_models:
        hidden = [32] if train.model["position_hidden"] else []
        train = train.replace(**_TINY_VQA, position_hidden=hidden)
    return train.replace(
        epochs=config.vqa_epochs, time_limit_s=config.vqa_time_limit_s, seed=config.seed
    )


def run_demo(config: DemoConfig, *, force: bool = False) -> Path:
    """Run every stage; return the path of the report.

    Raises:
        AlreadyExistsError: ``config.out`` holds files and ``force`` is not set.
    """
    from curiosity.errors import AlreadyExistsError

    out = Path(config.out)
    if out.exists() and any(out.iterdir()) and not force:
        raise AlreadyExistsError(f"{out} already exists; pass --force to replace it")
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    with _stage("dataset", timings):
        data, dataset = _dataset_stage(config, out)
    with _stage("vqa", timings):
        checkpoint, vqa_report = _vqa_stage(config, data, out)
    with _stage("agents", timings):
        results = _agents_stage(config, out, checkpoint)
    return _write_report(out, config, dataset, vqa_report, results, timings)


@contextlib.contextmanager
def _stage(name: str, timings: dict[str, float]) -> Iterator[None]:
    """Log the stage's start; record its wall time in ``timings[name]``."""
    log.info("stage: %s", name)
    start = time.perf_counter()
    yield
    timings[name] = time.perf_counter() - start


def _dataset_stage(config: DemoConfig, out: Path) -> tuple[Path, dict[str, Any]]:
    """Generate the one-hop dataset; its path and summary (``ane inspect``'s)."""
    from vqa.dataset.config import GenerateConfig
    from vqa.dataset.generate import generate
    from vqa.dataset.inspect import summarize

    data = out / "dataset.h5"
    generate(
        GenerateConfig(
            frames=config.frames, questions_per_frame=10, seed=config.seed, families=("one_hop",)
        ),
        data,
        workers=2,
        overwrite=True,
    )
    return data, summarize(data)


def _vqa_stage(config: DemoConfig, data: Path, out: Path) -> tuple[Path, dict[str, Any]]:
    """Train the VQA model and evaluate it on the test split; its checkpoint and report."""
    from vqa.evaluation.evaluate import evaluate, write_report
    from vqa.training.rundir import BEST
    from vqa.training.train import train

    vqa_dir = out / "vqa"
    train(vqa_train_config(config, data, vqa_dir), force=True)
    vqa_report = evaluate(vqa_dir / BEST, data, split="test")
    write_report(vqa_report, out / "vqa_eval")
    return vqa_dir / BEST, vqa_report


def agent_config(
    config: DemoConfig, method: Literal["ane", "ppo"], answers: str, vqa_checkpoint: Path
) -> AgentConfig:
    """The training config of one of the demo's agents (:data:`RUNS`): pixels, the dense goal
    task, the demo's budget and seed, the learned model's answers where ``answers`` is vqa."""
    from curiosity.training.config import TrainConfig

    return TrainConfig(
        task="goal",
        method=method,
        answers=answers,
        vqa_checkpoint=str(vqa_checkpoint) if answers == "vqa" else None,
        obs="pixels",
        steps=config.rl_steps,
        envs=config.envs,
        n_steps=config.n_steps,
        seed=config.seed,
        hidden=16 if config.tiny_models else 512,
    )


def _agents_stage(config: DemoConfig, out: Path, vqa_checkpoint: Path) -> dict[str, Any]:
    """Train and evaluate the three agents; their evaluations by name."""
    from curiosity.training.evaluate import evaluate
    from curiosity.training.run import train

    results: dict[str, Any] = {}
    for name, method, answers in RUNS:
        run_dir = out / "runs" / name
        train(agent_config(config, method, answers, vqa_checkpoint), run_dir, force=True)
        results[name] = evaluate(run_dir, episodes=config.eval_episodes)
    return results


def _can_and_cannot(config: DemoConfig) -> list[str]:
    """What the demo's own runs can and cannot show (the report's second-to-last section)."""
    return [
        "## What this run can and cannot show",
        "",
        "It **can** show that every stage works together on this machine: frames rendered and "
        "questions answered by the world, a VQA model that learns to answer them from pixels "
        "(its test accuracy above), its answers used as the curiosity signal inside RL (their "
        "accuracy and flip precision and recall on the agent's own states, in the table), and "
        "three agents trained and evaluated on fresh episodes.",
        "",
        f"It **cannot** show which method is better. It is one seed and {config.rl_steps:,} "
        "steps per agent on the dense goal task, where plain PPO is best by design (the reward "
        "already says where to go); the paper's claims are about the sparse ordering task, "
        "which takes 10⁵-10⁶ steps per run and several seeds to separate the methods. Those "
        "studies are summarised below.",
    ]


def _num(value: float | None, missing: str = "n/a") -> str:
    """A metric to three decimals; ``missing`` where it is undefined (None or NaN, e.g. the
    precision of a model that never predicts a flip, or a metric a run does not log)."""
    return missing if value is None or value != value else f"{value:.3f}"


def _write_report(
    out: Path,
    config: DemoConfig,
    dataset: dict[str, Any],
    vqa_report: dict[str, Any],
    results: dict[str, Any],
    timings: dict[str, float],
) -> Path:
    """Write the curves, ``report.md`` and ``summary.json`` into ``out``; the report's path."""
    from curiosity.io import atomic_output
    from curiosity.provenance import provenance
    from curiosity.training.rundir import read_metrics

    curves = {name: read_metrics(out / "runs" / name / "metrics.csv") for name, _, _ in RUNS}
    png = _plot(curves, out / "curves.png")
    lines = [
        *_header_lines(config, dataset, vqa_report, timings),
        *_agent_lines(png.name, curves, results, timings),
        "",
        *_can_and_cannot(config),
        "",
        studies_section(out, checkout_results()),
    ]
    report = out / "report.md"
    with atomic_output(report) as tmp:
        tmp.write_text("\n".join(lines))
    summary = {**_summary_json(config, dataset, vqa_report, results, timings)}
    summary["provenance"] = provenance()
    with atomic_output(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return report


def _header_lines(
    config: DemoConfig,
    dataset: dict[str, Any],
    vqa_report: dict[str, Any],
    timings: dict[str, float],
) -> list[str]:
    """The report's title and its dataset and VQA model sections."""
    accuracy = vqa_report["accuracy"]
    flip = vqa_report["flip"]["overall"]
    one_hop = dataset["families"]["one_hop"]
    return [
        "# Ask & Explore demo",
        "",
        f"Every stage ran for real (seed {config.seed}); sizes: {json.dumps(asdict(config))}.",
        "",
        "## VQA dataset",
        "",
        f"{dataset['frames']} frames, {dataset['rows']} one-hop questions, true fraction "
        f"{one_hop['true_fraction']}, flip rate "
        f"{one_hop['flip_rate']} ({timings['dataset']:.0f} s).",
        "",
        f"## VQA model (recipe `{config.vqa_recipe}`, test split)",
        "",
        f"accuracy {_num(accuracy['overall']['acc'])} (majority baseline "
        f"{_num(accuracy['majority_baseline'])}); flip detection precision "
        f"{_num(flip['precision'])}, recall {_num(flip['recall'])}, F1 {_num(flip['f1'])} "
        f"({timings['vqa']:.0f} s). Details: "
        "`vqa_eval.txt`, `vqa_eval.png`.",
        "",
    ]


def _agent_lines(
    png: str,
    curves: dict[str, list[dict[str, float]]],
    results: dict[str, Any],
    timings: dict[str, float],
) -> list[str]:
    """The agents' section: the learning curves (the image ``png``) and one table row each."""
    lines = [
        "## Agents on the dense goal task",
        "",
        f"![learning curves]({png})",
        "",
        "| agent | train steps | eval success | eval return | learned-answer accuracy "
        "| flip precision | flip recall |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, _, _ in RUNS:
        last = curves[name][-1] if curves[name] else {}
        learned = [
            _num(last.get(key), "-") for key in ("answer_accuracy", "flip_precision", "flip_recall")
        ]
        lines.append(
            f"| {name} | {results[name]['trained_steps']} | {results[name]['success_rate']:.2f} | "
            f"{results[name]['return_mean']:.2f} | {' | '.join(learned)} |"
        )
    return [*lines, "", f"Agents: {timings['agents']:.0f} s."]


def _summary_json(
    config: DemoConfig,
    dataset: dict[str, Any],
    vqa_report: dict[str, Any],
    results: dict[str, Any],
    timings: dict[str, float],
) -> dict[str, Any]:
    """``summary.json`` but its provenance: the sizes, timings and every stage's figures."""
    return {
        "config": asdict(config),
        "timings_s": timings,
        "dataset": dataset,
        "vqa": {"accuracy": vqa_report["accuracy"], "flip": vqa_report["flip"]["overall"]},
        "agents": results,
    }


def _plot(curves: dict[str, list[dict[str, float]]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from curiosity.io import atomic_output

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for name, rows in curves.items():
        steps = [r["timesteps"] for r in rows]
        axes[0].plot(steps, [r["success_rate"] for r in rows], label=name, marker=".")
        axes[1].plot(steps, [r["int_reward_raw_mean"] for r in rows], label=name, marker=".")
    axes[0].set(xlabel="environment steps", ylabel="success rate (episodes of the rollout)")
    axes[1].set(xlabel="environment steps", ylabel="raw intrinsic reward per step")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


# --- The report's last section: what the full studies found (docs/results.md of the checkout)

SUMMARY_START = "<!-- summary:start -->"
"""The line that opens the summary of docs/results.md (the headline figure, the claims table)."""
SUMMARY_END = "<!-- summary:end -->"
"""The line that closes it."""
CLAIMS_HEADING = "## The paper's claims, judged"
"""The section of docs/results.md the report falls back to where the summary markers are missing."""
STUDIES_HEADING = "## What the full studies found (docs/results, not this run)"
"""The heading of the report's last section."""
HEADLINE_FIGURE = Path("figures") / "headline.png"
"""The headline figure, relative to docs/."""

_LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)((?:\s+\"[^\"]*\")?\))")
_EXTERNAL = re.compile(r"^(?:[a-zA-Z][a-zA-Z0-9+.-]*:|/)")


def checkout_results() -> Path | None:
    """docs/results.md of the checkout this package runs from; None when it runs from an
    installation without the repository's docs."""
    path = Path(__file__).resolve().parent.parent / "docs" / "results.md"
    return path if path.is_file() else None


def _link_from(target: str, docs: Path, results: Path, report_dir: Path) -> str:
    """``target``, a link written in ``results`` (a file in ``docs``), as seen from a file in
    ``report_dir``: relative paths and bare ``#anchors`` are rewritten (relative within the
    checkout, absolute from a folder outside it), URLs and absolute paths kept."""
    if _EXTERNAL.match(target):
        return target
    path, sep, anchor = target.partition("#")
    resolved = ((docs / path) if path else results).resolve()
    if not report_dir.resolve().is_relative_to(docs.resolve().parent):
        return resolved.as_posix() + sep + anchor  # a report outside the checkout
    return Path(os.path.relpath(resolved, report_dir.resolve())).as_posix() + sep + anchor


def relink(markdown: str, results: Path, report_dir: Path) -> str:
    """Markdown written in ``results`` with its relative links and images rewritten to work
    from a file in ``report_dir``.

    Example:
        >>> relink("[a](vqa_model.md#x) ![f](figures/h.png) [u](https://e.org)",
        ...        Path("/r/docs/results.md"), Path("/r/data/demo"))
        '[a](../../docs/vqa_model.md#x) ![f](../../docs/figures/h.png) [u](https://e.org)'
    """
    docs = results.parent
    return _LINK.sub(lambda m: m[1] + _link_from(m[2], docs, results, report_dir) + m[3], markdown)


def _summary(text: str) -> str | None:
    """The lines between the summary markers (None: no complete pair)."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if line.strip() == SUMMARY_START]
    ends = [i for i, line in enumerate(lines) if line.strip() == SUMMARY_END]
    if not starts or not ends or ends[0] <= starts[0]:
        return None
    return "\n".join(lines[starts[0] + 1 : ends[0]]).strip("\n")


def _claims_table(text: str) -> str | None:
    """The claims section of docs/results.md, without its heading (None: no such section)."""
    lines = text.splitlines()
    if CLAIMS_HEADING not in (line.strip() for line in lines):
        return None
    start = [line.strip() for line in lines].index(CLAIMS_HEADING) + 1
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("## ")), len(lines))
    return "\n".join(lines[start:end]).strip("\n")


def studies_section(report_dir: Path, results: Path | None) -> str:
    """The report's last section: the full studies' summary from ``results``
    (docs/results.md: the text between :data:`SUMMARY_START` and :data:`SUMMARY_END`, or,
    without them, its claims table and the headline figure where it exists), its links
    rewritten to work from ``report_dir``; where ``results`` is None or unreadable, where to
    find them.

    Args:
        report_dir: The folder the report is written to.
        results: docs/results.md of a checkout (:func:`checkout_results`), or None.
    """
    head = [
        STUDIES_HEADING,
        "",
        "*Not this run:* what the project's full studies measured (several seeds per method, "
        "up to 10⁶ environment steps per run, on the sparse ordering task as well as the "
        "dense one), as docs/results.md of this checkout summarises it.",
        "",
    ]
    text = results.read_text(encoding="utf-8") if results is not None else None
    body = None if text is None else (_summary(text) or _claims_table(text))
    if results is None or body is None:
        where = (
            "not found next to this installation"
            if results is None
            else (f"{results} has neither a summary nor the claims table")
        )
        return "\n".join(
            head[:2]
            + [
                f"docs/results.md {where}: the full studies' findings (the headline figure "
                "and the paper's claims, judged) are in docs/results.md of the project's "
                "repository.",
                "",
            ]
        )
    if HEADLINE_FIGURE.as_posix() not in body and (results.parent / HEADLINE_FIGURE).is_file():
        body = f"![what the studies found]({HEADLINE_FIGURE.as_posix()})\n\n{body}"
    link = _link_from("", results.parent, results, report_dir)
    return "\n".join(
        [
            *head,
            relink(body, results, report_dir),
            "",
            f"The detail, the commands and every study: [docs/results.md]({link}).",
            "",
        ]
    )
