"""The end-to-end demo (``ane demo``, ``make demo``): every stage of the pipeline, for real.

1. generate a small one-hop VQA dataset from environment episodes;
2. train the VQA model (``--recipe keypoints``, docs/vqa_model.md) on it briefly and evaluate
   it (accuracy, flip detection);
3. train PPO on the dense goal task with Ask & Explore on ground-truth answers, Ask & Explore on
   the learned model's answers, and plain PPO, for a short budget;
4. evaluate the three policies on fresh seeds;
5. write a report: learning curves (PNG), a table (Markdown) and the VQA metrics.

The default takes about 12 minutes on a 2-core CPU; ``quick=True`` runs every stage at a
toy size in well under a minute (what CI runs).
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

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
        vqa_time_limit_s: Wall-time budget of VQA training. On the 2-core development VM it
            ends the run at about step 2 850 of the 12 epochs' 3 612 (test accuracy 0.945);
            because it is a wall-clock budget, the VQA model, and so the learned-answer agent,
            can differ slightly between two demo runs. Everything else is fixed by the seed.
            (Ending by epochs instead, 9 epochs in the same time, reached only 0.873.)
        vqa_epochs: Epoch budget of VQA training (the cosine schedule's length).
        rl_steps: Environment steps of each of the three agents.
        envs: Parallel environments of each agent.
        n_steps: PPO rollout length.
        eval_episodes: Evaluation episodes per agent.
        seed: The one seed.
        tiny_models: Use toy-sized networks (the quick demo).
    """

    out: str = "data/demo"
    frames: int = 12_000
    vqa_time_limit_s: float = 360.0
    vqa_epochs: int = 12
    rl_steps: int = 12_288
    envs: int = 8
    n_steps: int = 128
    eval_episodes: int = 20
    seed: int = 0
    tiny_models: bool = False


QUICK = DemoConfig(frames=240, vqa_time_limit_s=60.0, vqa_epochs=1, rl_steps=64, envs=2,
                   n_steps=16, eval_episodes=2, tiny_models=True)  # fmt: skip


def run_demo(config: DemoConfig, *, force: bool = False) -> Path:
    """Run every stage; return the path of the report."""
    from curiosity.training.config import TrainConfig
    from curiosity.training.evaluate import evaluate as evaluate_policy
    from curiosity.training.run import train as train_agent
    from vqa.dataset.config import GenerateConfig
    from vqa.dataset.generate import generate
    from vqa.dataset.inspect import summarize
    from vqa.evaluate import evaluate as evaluate_vqa
    from vqa.evaluate import write_report
    from vqa.train import TrainConfig as VQATrainConfig
    from vqa.train import train as train_vqa

    out = Path(config.out)
    if out.exists() and any(out.iterdir()) and not force:
        raise FileExistsError(f"{out} already exists; pass --force to replace it")
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    def stage(name: str) -> Any:
        log.info("stage: %s", name)
        timings[name] = time.perf_counter()
        return name

    stage("dataset")
    data = out / "dataset.h5"
    generate(GenerateConfig(frames=config.frames, questions_per_frame=10, seed=config.seed,
                            families=("one_hop",)), data, workers=2, overwrite=True)  # fmt: skip
    dataset = summarize(data)
    timings["dataset"] = time.perf_counter() - timings["dataset"]

    stage("vqa")
    vqa_dir = out / "vqa"
    # the recipe of docs/vqa_model.md
    vqa_config = VQATrainConfig(data=str(data), out=str(vqa_dir)).with_recipe("keypoints")
    if config.tiny_models:
        vqa_config = replace(
            vqa_config, cnn_channels=8, keypoints=6, wordvec_dim=16, rnn_dim=16, fc_dims=(32,)
        )
    vqa_config = replace(
        vqa_config,
        epochs=config.vqa_epochs,
        time_limit_s=config.vqa_time_limit_s,
        seed=config.seed,
    )
    train_vqa(vqa_config, force=True)
    vqa_report = evaluate_vqa(vqa_dir / "best.pt", data, split="test")
    write_report(vqa_report, out / "vqa_eval")
    timings["vqa"] = time.perf_counter() - timings["vqa"]

    stage("agents")
    results: dict[str, Any] = {}
    for name, method, answers in RUNS:
        run_dir = out / "runs" / name
        train_agent(TrainConfig(
            task="goal", method=method, answers=answers,
            vqa_checkpoint=str(vqa_dir / "best.pt") if answers == "vqa" else None,
            obs="pixels", steps=config.rl_steps, envs=config.envs, n_steps=config.n_steps,
            seed=config.seed, hidden=16 if config.tiny_models else 512,
        ), run_dir, force=True)  # fmt: skip
        results[name] = evaluate_policy(run_dir, episodes=config.eval_episodes)
    timings["agents"] = time.perf_counter() - timings["agents"]

    return _write_report(out, config, dataset, vqa_report, results, timings)


def _num(value: float | None, missing: str = "n/a") -> str:
    """A metric to three decimals; ``missing`` where it is undefined (None or NaN, e.g. the
    precision of a model that never predicts a flip, or a metric a run does not log)."""
    return missing if value is None or value != value else f"{value:.3f}"


def _write_report(out: Path, config: DemoConfig, dataset: dict[str, Any],
                  vqa_report: dict[str, Any], results: dict[str, Any],
                  timings: dict[str, float]) -> Path:  # fmt: skip
    from curiosity.io import atomic_output
    from curiosity.provenance import provenance
    from curiosity.training.rundir import read_metrics

    curves = {name: read_metrics(out / "runs" / name / "metrics.csv") for name, _, _ in RUNS}
    png = _plot(curves, out / "curves.png")
    accuracy = vqa_report["accuracy"]
    flip = vqa_report["flip"]["overall"]
    lines = [
        "# Ask & Explore demo", "",
        f"Every stage ran for real (seed {config.seed}); sizes: {json.dumps(asdict(config))}.", "",
        "## VQA dataset", "",
        f"{dataset['frames']} frames, {dataset['rows']} one-hop questions, true fraction "
        f"{dataset['families']['one_hop']['true_fraction']}, flip rate "
        f"{dataset['families']['one_hop']['flip_rate']} ({timings['dataset']:.0f} s).", "",
        "## VQA model (keypoint recipe, test split)", "",
        f"accuracy {_num(accuracy['overall']['acc'])} (majority baseline "
        f"{_num(accuracy['majority_baseline'])}); flip detection precision "
        f"{_num(flip['precision'])}, recall {_num(flip['recall'])}, F1 {_num(flip['f1'])} "
        f"({timings['vqa']:.0f} s). Details: "
        "`vqa_eval.txt`, `vqa_eval.png`.", "",
        "## Agents on the dense goal task", "",
        f"![learning curves]({png.name})", "",
        "| agent | train steps | eval success | eval return | learned-answer accuracy "
        "| flip precision | flip recall |",
        "|---|---|---|---|---|---|---|",
    ]  # fmt: skip
    for name, _, _ in RUNS:
        last = curves[name][-1] if curves[name] else {}
        learned = [
            _num(last.get(key), "-") for key in ("answer_accuracy", "flip_precision", "flip_recall")
        ]
        lines.append(
            f"| {name} | {results[name]['trained_steps']} | {results[name]['success_rate']:.2f} | "
            f"{results[name]['return_mean']:.2f} | {' | '.join(learned)} |"
        )
    lines += [
        "",
        f"Agents: {timings['agents']:.0f} s. A short budget: the numbers show the "
        "pipeline works, not which method is better (see docs/results.md).",
        "",
    ]
    report = out / "report.md"
    with atomic_output(report) as tmp:
        tmp.write_text("\n".join(lines))
    with atomic_output(out / "summary.json") as tmp:
        tmp.write_text(json.dumps({"config": asdict(config), "timings_s": timings,
                                   "dataset": dataset, "vqa": {"accuracy": accuracy, "flip": flip},
                                   "agents": results, "provenance": provenance()},
                                  indent=2, default=str) + "\n")  # fmt: skip
    return report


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
