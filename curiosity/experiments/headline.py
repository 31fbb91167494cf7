"""The headline figure of the committed results (``ane report docs/results --headline PNG``):
the final success of every method on the full ordering rule and on rung ``r1`` at 10⁶ steps
(the ``sparsity-long`` study), one dot per seed, the IQM with its bootstrap 95% interval, and
the random policy's and the one-step greedy planner's success per episode as lines.

It is drawn from the committed files alone (``runs.csv`` and ``reference.csv``), with the
statistics of the study's own report (:func:`~curiosity.experiments.scoring.summarize`, the
same bootstrap), so its numbers are those of ``docs/results/sparsity-long/report``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from curiosity.errors import CommandError
from curiosity.experiments import results, stats
from curiosity.experiments.reading import read_reference
from curiosity.experiments.records import Run, setting_of
from curiosity.experiments.scoring import summarize
from curiosity.io import atomic_output

if TYPE_CHECKING:
    from matplotlib.axes import Axes

STUDY = "sparsity-long"
"""The study the headline figure shows."""

SETTINGS = {"ordering": "full ordering rule", "ordering/r1": "rung r1"}
"""The panels: setting -> title."""

METHODS = {"ppo": "PPO", "icm": "ICM", "rnd": "RND", "ane": "Ask & Explore"}
"""The methods, in the order drawn, and their names."""

REFERENCE = {"random": ("random policy", ":"), "greedy": ("greedy planner", "--")}


def method_row(
    runs: list[Run], setting: str, method: str, *, resamples: int, seed: int
) -> dict[str, Any] | None:
    """One method's column of a panel: its runs on the setting in seed order, their final
    success, its IQM and interval (:func:`~curiosity.experiments.scoring.summarize`) and how
    many seeds solve the task (final success above 0.5); None without a run."""
    these = sorted(
        (r for r in runs if setting_of(r.config) == setting and r.config.get("method") == method),
        key=lambda r: int(r.config.get("seed", 0)),
    )
    if not these:
        return None
    values = [r.scores["final_success"] for r in these]
    summary = summarize(values, resamples=resamples, seed=seed)
    seeds = [r.config.get("seed") for r in these]
    return {
        "method": method,
        "name": METHODS[method],
        "seeds": seeds,
        "values": values,
        "seed_set": stats.seed_set(seeds),
        "iqm": summary["iqm"],
        "ci": summary["ci"],
        "solved": sum(v > 0.5 for v in values),
    }


def headline_data(
    root: str | Path,
    *,
    resamples: int = stats.RESAMPLES,
    seed: int = 0,
) -> dict[str, Any]:
    """The headline's numbers from a folder of results directories.

    Args:
        root: The folder (``docs/results``) holding :data:`STUDY` and ``reference.csv``.
        resamples: Bootstrap resamples (the report's default).
        seed: Seed of the bootstrap (the report's default).

    Returns:
        ``{"study", "steps", "panels": [{"setting", "title", "reference": {policy: rate},
        "methods": [{"method", "name", "seeds", "values", "seed_set", "iqm", "ci",
        "solved"}]}]}``; ``solved`` counts the seeds whose final success exceeds 0.5.

    Raises:
        CommandError: The folder lacks the study or one of its settings.
    """
    folder = Path(root) / STUDY
    if not results.is_results_dir(folder):
        raise CommandError(f"the headline figure needs the {STUDY} results in {root}")
    study, runs = results.read_results(folder)
    reference = read_reference(
        folder.parent / "reference.csv" if (folder.parent / "reference.csv").is_file() else None
    )
    panels = []
    for setting, title in SETTINGS.items():
        methods = []
        for method in METHODS:
            row = method_row(runs, setting, method, resamples=resamples, seed=seed)
            if row is None:
                raise CommandError(f"{folder} has no {method} run on {setting}")
            methods.append(row)
        panels.append(
            {
                "setting": setting,
                "title": title,
                "methods": methods,
                "reference": {
                    p: reference[(setting, p)] for p in REFERENCE if (setting, p) in reference
                },
            }
        )
    return {"study": STUDY, "steps": study.get("steps"), "panels": panels}


def _draw_method(ax: Axes, x: int, method: dict[str, Any]) -> None:
    """One method's seeds (dots side by side) and its IQM with the interval (a bar)."""
    n = len(method["values"])
    offsets = [(i - (n - 1) / 2) * 0.07 for i in range(n)]
    ax.scatter(
        [x + o for o in offsets],
        method["values"],
        s=22,
        color=f"C{x}",
        zorder=3,
        edgecolor="black",
        linewidth=0.4,
    )
    low, high = method["ci"]
    ax.errorbar(
        [x + 0.3],
        [method["iqm"]],
        yerr=[[method["iqm"] - low], [high - method["iqm"]]],
        fmt="_",
        color="black",
        markersize=12,
        capsize=3,
        lw=1,
        zorder=2,
    )


def _draw_panel(ax: Axes, panel: dict[str, Any]) -> None:
    """One setting: its methods, the reference policies as lines, the title and axes."""
    for x, m in enumerate(panel["methods"]):
        _draw_method(ax, x, m)
    for policy, (label, style) in REFERENCE.items():
        rate = panel["reference"].get(policy)
        if rate is not None:
            ax.axhline(rate, color="0.35", ls=style, lw=1)
            ax.text(
                -0.45,
                rate + 0.015,
                f"{label}: {100 * rate:.2g}% per episode",
                fontsize=7,
                color="0.25",
                va="bottom",
            )
    seeds = panel["methods"][0]
    ax.set_title(
        f"{panel['title']} ({len(seeds['values'])} {seeds['seed_set']} seeds per method)",
        fontsize=10,
    )
    ax.set_xticks(range(len(panel["methods"])), [m["name"] for m in panel["methods"]])
    ax.set_xlim(-0.5, len(panel["methods"]) - 0.3)
    ax.set_ylim(-0.05, 1.05)
    ax.grid(axis="y", alpha=0.3)


def plot_headline(data: dict[str, Any], path: str | Path) -> Path:
    """Draw :func:`headline_data`'s numbers: one panel per setting, one column per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(data["panels"]), figsize=(9.5, 3.9), squeeze=False, sharey=True)
    for ax, panel in zip(axes[0], data["panels"], strict=True):
        _draw_panel(ax, panel)
    axes[0][0].set_ylabel("final success rate")
    steps = data.get("steps")
    budget = f"{steps:,} steps" if isinstance(steps, int) else "the study's budget"
    fig.suptitle(
        f"Final success at {budget} ({data['study']}): one dot per seed; bar: IQM "
        "and bootstrap 95% CI",
        fontsize=10,
    )
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def headline_markdown(data: dict[str, Any]) -> str:
    """The headline's numbers as a Markdown table (printed by ``ane report --headline``)."""
    lines = [
        f"# Headline: final success ({data['study']})",
        "",
        "| setting | method | seeds | final success per seed | IQM [95% CI] | solved "
        "(> 0.5) | random policy | greedy planner |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for panel in data["panels"]:
        ref = panel["reference"]
        for m in panel["methods"]:
            per_seed = ", ".join(f"{v:.3f}" for v in m["values"])
            low, high = m["ci"]
            lines.append(
                f"| {panel['setting']} | {m['name']} | {len(m['values'])} "
                f"({m['seed_set']}) | {per_seed} | {m['iqm']:.3f} [{low:.3f}, "
                f"{high:.3f}] | {m['solved']} of {len(m['values'])} | "
                f"{ref.get('random', float('nan')):.4f} | "
                f"{ref.get('greedy', float('nan')):.4f} |"
            )
    return "\n".join([*lines, ""])
