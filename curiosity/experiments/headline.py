"""The headline figure of the committed results (``ane report docs/results --headline PNG``):
the final success of every method on the full ordering rule at 10⁶ steps over the 15 seeds of
the ``confirm`` study (held-out seeds 5-14 and the selection seeds 0-4 it borrows from
``sparsity-long``), and on rung ``r1`` at 10⁶ steps (``sparsity-long``, seeds 0-4); one dot per
seed, the IQM with its bootstrap 95% interval, and the random policy's and the one-step greedy
planner's success per episode as lines.

It is drawn from the committed files alone (``runs.csv`` and ``reference.csv``), with the
statistics of the studies' own reports (:func:`~curiosity.experiments.scoring.summarize`, the
same bootstrap), so its numbers are those of ``docs/results/STUDY/report``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from curiosity.errors import CommandError
from curiosity.experiments import results, stats
from curiosity.experiments.reading import read_reference
from curiosity.experiments.records import Run, completed, setting_of
from curiosity.experiments.scoring import summarize
from curiosity.io import atomic_output

if TYPE_CHECKING:
    from matplotlib.axes import Axes


@dataclass(frozen=True)
class Method:
    """A column of a panel: its key, its name and the config fields its runs hold."""

    key: str
    name: str
    fields: tuple[tuple[str, Any], ...]

    def holds(self, run: Run) -> bool:
        """Whether a run is one of this method's (fields a run does not record count as this
        version resolves them, :func:`~curiosity.experiments.records.completed`)."""
        config = completed(run.config)
        return all(config.get(k) == v for k, v in self.fields)


@dataclass(frozen=True)
class Panel:
    """A panel: the study it is drawn from, the setting, its title and its methods."""

    study: str
    setting: str
    title: str
    methods: tuple[Method, ...]


FOUR = (
    Method("ppo", "PPO", (("method", "ppo"),)),
    Method("icm", "ICM", (("method", "icm"),)),
    Method("rnd", "RND", (("method", "rnd"),)),
    Method("ane", "Ask & Explore", (("method", "ane"), ("questions_per_step", 1))),
)
"""The four methods of the paper, in the order drawn."""

EIGHT = Method("ane8", "AnE, n = 8", (("method", "ane"), ("questions_per_step", 8)))
"""Ask & Explore with eight questions per step."""

PANELS = (
    Panel("confirm", "ordering", "full ordering rule", (*FOUR, EIGHT)),
    Panel("sparsity-long", "ordering/r1", "rung r1", FOUR),
)
"""The panels, left to right."""

REFERENCE = {"random": ("random policy", ":"), "greedy": ("greedy planner", "--")}


def method_row(
    runs: list[Run], setting: str, method: Method, *, resamples: int, seed: int
) -> dict[str, Any] | None:
    """One method's column of a panel: its runs on the setting in seed order, their final
    success, its IQM and interval (:func:`~curiosity.experiments.scoring.summarize`) and how
    many seeds solve the task (final success above 0.5), of them and of the held-out seeds
    alone; None without a run."""
    these = sorted(
        (r for r in runs if setting_of(r.config) == setting and method.holds(r)),
        key=lambda r: int(r.config.get("seed", 0)),
    )
    if not these:
        return None
    values = [r.scores["final_success"] for r in these]
    summary = summarize(values, resamples=resamples, seed=seed)
    seeds = [int(r.config.get("seed", 0)) for r in these]
    held_out = [s >= stats.HELD_OUT_FROM for s in seeds]
    return {
        "method": method.key,
        "name": method.name,
        "seeds": seeds,
        "values": values,
        "held_out": held_out,
        "seed_set": stats.seed_set(seeds),
        "iqm": summary["iqm"],
        "ci": summary["ci"],
        "solved": sum(v > 0.5 for v in values),
        "solved_held_out": sum(v > 0.5 for v, h in zip(values, held_out, strict=True) if h),
        "n_held_out": sum(held_out),
    }


def panel_data(
    root: Path, panel: Panel, reference: dict[tuple[str, str], float], *, resamples: int, seed: int
) -> dict[str, Any]:
    """One panel's numbers from its study's results directory.

    Raises:
        CommandError: The folder lacks the study, or the study a method on the setting.
    """
    folder = root / panel.study
    if not results.is_results_dir(folder):
        raise CommandError(f"the headline figure needs the {panel.study} results in {root}")
    study, runs = results.read_results(folder)
    methods = []
    for method in panel.methods:
        row = method_row(runs, panel.setting, method, resamples=resamples, seed=seed)
        if row is None:
            raise CommandError(f"{folder} has no {method.name} run on {panel.setting}")
        methods.append(row)
    return {
        "study": panel.study,
        "steps": study.get("steps"),
        "setting": panel.setting,
        "title": panel.title,
        "methods": methods,
        "reference": {
            p: reference[(panel.setting, p)] for p in REFERENCE if (panel.setting, p) in reference
        },
    }


def headline_data(
    root: str | Path,
    *,
    resamples: int = stats.RESAMPLES,
    seed: int = 0,
) -> dict[str, Any]:
    """The headline's numbers from a folder of results directories.

    Args:
        root: The folder (``docs/results``) holding every panel's study and ``reference.csv``.
        resamples: Bootstrap resamples (the report's default).
        seed: Seed of the bootstrap (the report's default).

    Returns:
        ``{"panels": [{"study", "steps", "setting", "title", "reference": {policy: rate},
        "methods": [{"method", "name", "seeds", "values", "held_out", "seed_set", "iqm", "ci",
        "solved", "solved_held_out", "n_held_out"}]}]}``; ``solved`` counts the seeds whose
        final success exceeds 0.5, ``solved_held_out`` those of them from seed 5 on.

    Raises:
        CommandError: The folder lacks a panel's study or one of its methods.
    """
    root = Path(root)
    csv = root / "reference.csv"
    reference = read_reference(csv if csv.is_file() else None)
    return {
        "panels": [
            panel_data(root, panel, reference, resamples=resamples, seed=seed) for panel in PANELS
        ]
    }


def _draw_method(ax: Axes, x: int, method: dict[str, Any]) -> None:
    """One method's seeds (dots side by side: filled held-out seeds, hollow selection seeds)
    and its IQM with the interval (a bar)."""
    n = len(method["values"])
    step = min(0.07, 0.5 / n)
    offsets = [(i - (n - 1) / 2) * step for i in range(n)]
    colour = f"C{x}"
    ax.scatter(
        [x + o for o in offsets],
        method["values"],
        s=22,
        c=[colour if h else "white" for h in method["held_out"]],
        zorder=3,
        edgecolors=[colour if not h else "black" for h in method["held_out"]],
        linewidths=[0.4 if h else 1.2 for h in method["held_out"]],
    )
    low, high = method["ci"]
    ax.errorbar(
        [x + 0.33],
        [method["iqm"]],
        yerr=[[method["iqm"] - low], [high - method["iqm"]]],
        fmt="_",
        color="black",
        markersize=12,
        capsize=3,
        lw=1,
        zorder=2,
    )


def _tick(method: dict[str, Any]) -> str:
    """A column's label: the method and how many of its seeds solve the task."""
    solved = f"{method['solved']}/{len(method['values'])} solve"
    if 0 < method["n_held_out"] < len(method["values"]):
        solved += f"\n({method['solved_held_out']}/{method['n_held_out']} held-out)"
    return f"{method['name']}\n{solved}"


def _seeds(panel: dict[str, Any]) -> str:
    """How many seeds a panel's methods have (``15 pooled seeds per method``; a range where
    they differ: ``5-15 seeds per method``)."""
    counts = sorted({len(m["values"]) for m in panel["methods"]})
    if len(counts) == 1:
        return f"{counts[0]} {panel['methods'][0]['seed_set']} seeds per method"
    return f"{counts[0]}-{counts[-1]} seeds per method"


def _draw_panel(ax: Axes, panel: dict[str, Any]) -> None:
    """One setting: its methods, the reference policies as lines, the title and axes."""
    for x, m in enumerate(panel["methods"]):
        _draw_method(ax, x, m)
    for policy, (label, style) in REFERENCE.items():
        rate = panel["reference"].get(policy)
        if rate is not None:
            ax.axhline(
                rate, color="0.35", ls=style, lw=1, label=f"{label}: {100 * rate:.2g}% per episode"
            )
    if panel["reference"]:  # a legend: labels on the lines hid the dots beside them
        ax.legend(loc="center left", fontsize=7, framealpha=0.9, handlelength=2.5)
    steps = panel["steps"]
    budget = f", {steps:,} steps" if isinstance(steps, int) else ""
    ax.set_title(f"{panel['title']}{budget}\n{panel['study']}: {_seeds(panel)}", fontsize=9)
    ax.set_xticks(range(len(panel["methods"])), [_tick(m) for m in panel["methods"]], fontsize=7.5)
    ax.set_xlim(-0.5, len(panel["methods"]) - 0.3)
    ax.set_ylim(-0.05, 1.05)
    ax.grid(axis="y", alpha=0.3)


def plot_headline(data: dict[str, Any], path: str | Path) -> Path:
    """Draw :func:`headline_data`'s numbers: one panel per setting, one column per method,
    each panel as wide as its columns."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    widths = [len(p["methods"]) for p in data["panels"]]
    fig, axes = plt.subplots(
        1,
        len(data["panels"]),
        figsize=(1.25 * sum(widths) + 1.0, 4.2),
        squeeze=False,
        sharey=True,
        gridspec_kw={"width_ratios": widths},
    )
    for ax, panel in zip(axes[0], data["panels"], strict=True):
        _draw_panel(ax, panel)
    axes[0][0].set_ylabel("final success rate")
    fig.suptitle(
        f"Final success per seed (filled: held-out seeds, {stats.HELD_OUT_FROM} and up; hollow: "
        f"selection seeds 0-{stats.HELD_OUT_FROM - 1}); bar: IQM and bootstrap 95% CI",
        fontsize=9.5,
    )
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def headline_markdown(data: dict[str, Any]) -> str:
    """The headline's numbers as a Markdown table (printed by ``ane report --headline``)."""
    lines = [
        "# Headline: final success",
        "",
        "| study | setting | method | seeds | final success per seed | IQM [95% CI] | solved "
        "(> 0.5) | random policy | greedy planner |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for panel in data["panels"]:
        ref = panel["reference"]
        for m in panel["methods"]:
            per_seed = ", ".join(f"{v:.3f}" for v in m["values"])
            low, high = m["ci"]
            n = len(m["values"])
            solved = f"{m['solved']} of {n}"
            if 0 < m["n_held_out"] < n:
                solved += f" ({m['solved_held_out']} of {m['n_held_out']} held-out)"
            lines.append(
                f"| {panel['study']} | {panel['setting']} | {m['name']} | {n} "
                f"({m['seed_set']}) | {per_seed} | {m['iqm']:.3f} [{low:.3f}, "
                f"{high:.3f}] | {solved} | "
                f"{ref.get('random', float('nan')):.4f} | "
                f"{ref.get('greedy', float('nan')):.4f} |"
            )
    return "\n".join([*lines, ""])
