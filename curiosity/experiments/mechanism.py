"""What the runs that solve a task did differently from those that fail: the attractor account's
numbers (docs/results/confirm/PLAN.md, "Mechanism"), described, not tested.

For every configuration whose runs log answer flips (the Ask & Explore arms), its runs are split
by outcome (*solving*: final success >= :data:`SOLVED`; *failing*: the rest) and each part gets,
over the last :data:`WINDOW` steps of each run, the mean of

* ``flips_per_question``: answer flips per question asked and step,
* ``pair_distance``: the mean distance between the spheres' centres (m),
* ``x_span``: the largest minus the smallest ``x`` of the centres (m),
* ``ordered_pairs``: how many of the ordering rule's four adjacent pairs hold,

as the mean over its runs with the smallest and largest run beside it. Every number comes from
the down-sampled curves (:func:`~curiosity.experiments.results.downsample`, the points of
``curves.csv``), so a sweep and its results directory give the same table. Runs trained before
these curves were logged (borrowed from older studies) are left out and counted.

The figure (``mechanism.png``) draws the same curves over the whole run, one thin line per run,
coloured by outcome, the last window shaded.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.experiments import stats
from curiosity.experiments.records import Group, Run
from curiosity.experiments.results import downsample
from curiosity.io import atomic_output
from curiosity.training.config import QUESTION_METHODS

SOLVED = 0.5
"""A run solves its task when its final success is at least this (the plan's criterion)."""

WINDOW = 100_000
"""The last steps of each run the table averages over (the plan's last 10⁵ steps)."""

METRICS: dict[str, str] = {
    "flips_per_question": "flips per question and step",
    "pair_distance": "mean pair distance (m)",
    "x_span": "x-span (m)",
    "ordered_pairs": "adjacent pairs of the rule",
}
"""The curves compared, and their names."""

FIGURE_METRICS = ("flips_per_question", "pair_distance", "x_span")
"""The curves the figure draws (the rows of its panels)."""

OUTCOMES = {"solving": "C2", "failing": "C3"}
"""The two outcomes and their colours."""


def has_mechanism(run: Run) -> bool:
    """Whether the run logged answer flips per question (a finite value somewhere)."""
    values = run.metrics.get("flips_per_question")
    return values is not None and bool(np.isfinite(np.asarray(values, dtype=float)).any())


def late_means(run: Run, window: int = WINDOW) -> dict[str, float]:
    """A run's mean of each of :data:`METRICS` over its down-sampled curve's points in its last
    ``window`` steps (NaN where it has none)."""
    curve = downsample(run.metrics)
    t = curve["timesteps"]
    late = t > t[-1] - window if len(t) else np.zeros(0, dtype=bool)
    out = {}
    for key in METRICS:
        values = curve[key][late]
        values = values[np.isfinite(values)]
        out[key] = float(values.mean()) if values.size else math.nan
    return out


def outcome(run: Run) -> str:
    """``solving`` or ``failing`` (:data:`SOLVED`)."""
    return "solving" if run.scores["final_success"] >= SOLVED else "failing"


def _spread(values: list[float]) -> dict[str, float]:
    """Mean, smallest and largest of the finite values (NaN for none)."""
    finite = np.array(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if not finite.size:
        return {"mean": math.nan, "low": math.nan, "high": math.nan}
    return {"mean": float(finite.mean()), "low": float(finite.min()), "high": float(finite.max())}


def mechanism_table(groups: list[Group], window: int = WINDOW) -> dict[str, Any] | None:
    """Solving against failing runs of each configuration that logs answer flips (None where no
    run does).

    Returns:
        ``{"window", "rows", "left_out"}``: one row per configuration and outcome that has
        runs, in the groups' order, solving first: ``{"configuration", "outcome", "seeds",
        "seed_set", "metrics": {name: {"mean", "low", "high"}}}`` (``low`` and ``high``: the
        smallest and largest run's value); ``left_out``: ``{"configuration", "runs"}`` of the
        Ask & Explore configurations (``QUESTION_METHODS``) with runs trained before these curves
        were logged (the other methods ask no questions: they are not in the table).
    """
    rows, left_out = [], []
    for group in groups:
        if group.config.get("method") not in QUESTION_METHODS:
            continue
        logged = [r for r in group.runs if has_mechanism(r)]
        if len(logged) < len(group.runs):
            left_out.append({"configuration": group.label, "runs": len(group.runs) - len(logged)})
        for name in OUTCOMES:
            runs = sorted(
                (r for r in logged if outcome(r) == name), key=lambda r: r.config.get("seed", 0)
            )
            if not runs:
                continue
            late = [late_means(r, window) for r in runs]
            seeds = [r.config.get("seed") for r in runs]
            rows.append(
                {
                    "configuration": group.label,
                    "outcome": name,
                    "seeds": seeds,
                    "seed_set": stats.seed_set(seeds),
                    "metrics": {k: _spread([v[k] for v in late]) for k in METRICS},
                }
            )
    return {"window": window, "rows": rows, "left_out": left_out} if rows else None


def plot_mechanism(groups: list[Group], path: Path, *, title: str, window: int = WINDOW) -> Path:
    """One column per configuration that logs answer flips, one row per curve of
    :data:`FIGURE_METRICS`: every run's curve, coloured by outcome, its last ``window`` steps
    shaded.

    Raises:
        ValueError: No run logs answer flips.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = [(g, [r for r in g.runs if has_mechanism(r)]) for g in groups]
    columns = [(g, runs) for g, runs in columns if runs]
    if not columns:
        raise ValueError("no run logs answer flips: no mechanism figure")
    rows = len(FIGURE_METRICS)
    fig, axes = plt.subplots(
        rows, len(columns), figsize=(max(3.6 * len(columns), 6.4), 2.5 * rows + 1.0), squeeze=False
    )
    for col, (group, runs) in enumerate(columns):
        counts = {name: sum(outcome(r) == name for r in runs) for name in OUTCOMES}
        drawn = [  # solving runs last, on top
            (outcome(r), downsample(r.metrics))
            for r in sorted(runs, key=lambda r: outcome(r) == "solving")
        ]
        end = max(float(curve["timesteps"][-1]) for _, curve in drawn)
        for row, key in enumerate(FIGURE_METRICS):
            ax = axes[row][col]
            for name, curve in drawn:
                ax.plot(curve["timesteps"], curve[key], color=OUTCOMES[name], lw=0.8, alpha=0.8)
            ax.axvspan(max(0.0, end - window), end, color="0.85", lw=0, zorder=0)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if row == 0:
                ax.set_title(
                    f"{group.label}\n"
                    + ", ".join(f"{n} {name}" for name, n in counts.items() if n),
                    fontsize=8,
                )
            if col == 0:
                ax.set_ylabel(METRICS[key], fontsize=8)
            if row == rows - 1:
                ax.set_xlabel("environment steps", fontsize=8)
    handles = [
        plt.Line2D(
            [],
            [],
            color=colour,
            lw=1.5,
            label=f"{name} run (final success {'>=' if name == 'solving' else '<'} {SOLVED})",
        )
        for name, colour in OUTCOMES.items()
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(
        f"{title}: what solving and failing runs did\n(one line per run; shaded: the last "
        f"{window:,} steps)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path
