"""Rendering for ``ane report``: learning-curve figures and the CSV and Markdown tables."""

from __future__ import annotations

import csv
import math
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from curiosity.experiments import stats
from curiosity.experiments.mechanism import METRICS as MECHANISM_METRICS
from curiosity.experiments.mechanism import SOLVED
from curiosity.experiments.records import Group, setting_of
from curiosity.experiments.scoring import (
    AGGREGATED,
    SCORES,
    VQA_REWARD,
    VQA_SCORES,
    ffill,
    label_without,
)
from curiosity.io import atomic_output

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CURVES = {"success_rate": "success rate", "ext_return_mean": "extrinsic return"}

PANEL_WIDTH = 5.2
"""Width of one panel of the curves and profiles figures, inches."""


def _suptitle(fig: Figure, text: str, panels: int) -> None:
    """The figure's title, wrapped to its width (one panel is narrower than most titles)."""
    fig.suptitle(textwrap.fill(text, width=int(PANEL_WIDTH * panels * 12)), fontsize=10)


TASK_TITLES = {
    "goal": "goal (dense reward)",
    "ordering": "ordering (sparse reward)",
    "none": "no task",
}


LEGEND_INSIDE_MAX = 4
"""Most configurations per panel whose legend is drawn inside the panel (else below it)."""


def _setting_title(setting: str, reference: dict[tuple[str, str], float]) -> str:
    task, _, rung = setting.partition("/")
    title = TASK_TITLES.get(task, task)
    if rung:
        title = f"ordering, rung {rung} (sparse reward)"
    random_rate = reference.get((setting, "random"))
    if random_rate is not None:
        title += f"; random {100 * random_rate:.2g}%"
    return title


def group_curve(group: Group, metric: str, *, resamples: int, seed: int) -> dict[str, Any]:
    """Mean and bootstrap band over the group's seeds, on the shortest run's timesteps."""
    shortest = min(group.runs, key=lambda r: r.metrics["timesteps"][-1])
    t = shortest.metrics["timesteps"]
    rows = []
    for run in group.runs:
        values = ffill(run.metrics.get(metric, np.full(len(run.metrics["timesteps"]), np.nan)))
        rows.append(np.interp(t, run.metrics["timesteps"], values))
    centre, low, high = stats.curve_band(np.vstack(rows), resamples=resamples, seed=seed)
    return {"timesteps": t, "mean": centre, "low": low, "high": high}


def plot_curves(
    groups: list[Group],
    metric: str,
    path: Path,
    *,
    title: str,
    resamples: int,
    seed: int,
    reference: dict[tuple[str, str], float] | None = None,
) -> Path:
    """One panel per task (and rung), one line (mean) and band (bootstrap 95%) per
    configuration, and the reference policies' success rates as horizontal lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reference = reference or {}
    settings = list(dict.fromkeys(setting_of(g.config) for g in groups))
    panels = {s: [g for g in groups if setting_of(g.config) == s] for s in settings}
    most = max(len(members) for members in panels.values())
    # More lines than fit beside the curves: each panel's legend goes below it.
    below = most > LEGEND_INSIDE_MAX
    height = 3.8 + (0.16 * (most + 2) + 0.3 if below else 0.0)
    fig, axes = plt.subplots(
        1, len(settings), figsize=(PANEL_WIDTH * len(settings), height), squeeze=False
    )
    for ax, (setting, members) in zip(axes[0], panels.items(), strict=True):
        for i, g in enumerate(members):
            curve = group_curve(g, metric, resamples=resamples, seed=seed)
            colour = f"C{i % 10}"
            label = f"{label_without(g.params, 'task', 'rung')} (n={len(g.runs)})"
            ax.plot(curve["timesteps"], curve["mean"], color=colour, label=label, lw=1.5)
            ax.fill_between(
                curve["timesteps"], curve["low"], curve["high"], color=colour, alpha=0.2, lw=0
            )
        if metric == "success_rate":
            for policy, style in (("random", ":"), ("greedy", "--")):
                rate = reference.get((setting, policy))
                if rate is not None:
                    ax.axhline(rate, color="0.3", ls=style, lw=1, label=f"{policy} policy")
        ax.set_title(_setting_title(setting, reference), fontsize=10)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(CURVES[metric])
        ax.grid(alpha=0.3)
        if below:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
        else:
            ax.legend(fontsize=7, loc="best")
    _suptitle(
        fig, f"{title}: {CURVES[metric]} (mean, bootstrap 95% band over seeds)", len(settings)
    )
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


PROFILE_THRESHOLDS = np.linspace(0.0, 1.0, 101)
"""The thresholds τ of the performance profiles."""


def plot_profiles(
    groups: list[Group],
    path: Path,
    *,
    title: str,
    resamples: int,
    seed: int,
    score: str = "final_success",
) -> Path:
    """Performance profiles of ``score``: one panel per task (and rung), one step line per
    configuration, the fraction of its runs scoring above τ with a bootstrap 95% band over its
    runs (:func:`~curiosity.experiments.stats.performance_profile_band`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    settings = list(dict.fromkeys(setting_of(g.config) for g in groups))
    panels = {s: [g for g in groups if setting_of(g.config) == s] for s in settings}
    most = max(len(members) for members in panels.values())
    below = most > LEGEND_INSIDE_MAX
    height = 3.8 + (0.16 * (most + 2) + 0.3 if below else 0.0)
    fig, axes = plt.subplots(
        1, len(settings), figsize=(PANEL_WIDTH * len(settings), height), squeeze=False
    )
    for ax, (setting, members) in zip(axes[0], panels.items(), strict=True):
        for i, g in enumerate(members):
            values = [r.scores[score] for r in g.runs]
            profile, low, high = stats.performance_profile_band(
                [values], PROFILE_THRESHOLDS, resamples=resamples, seed=seed
            )
            colour = f"C{i % 10}"
            label = f"{label_without(g.params, 'task', 'rung')} (n={len(g.runs)})"
            ax.step(PROFILE_THRESHOLDS, profile, where="post", color=colour, label=label, lw=1.5)
            ax.fill_between(
                PROFILE_THRESHOLDS, low, high, step="post", color=colour, alpha=0.15, lw=0
            )
        ax.set_title(TASK_TITLES.get(setting, setting), fontsize=10)
        task, _, rung = setting.partition("/")
        if rung:
            ax.set_title(f"ordering, rung {rung} (sparse reward)", fontsize=10)
        ax.set_xlabel(f"τ ({SCORES[score]})")
        ax.set_ylabel(f"fraction of runs with {SCORES[score]} > τ")
        ax.set_xlim(0, 1)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        if below:
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
        else:
            ax.legend(fontsize=7, loc="best")
    _suptitle(
        fig,
        f"{title}: performance profiles of the {SCORES[score]} (bootstrap 95% band over runs)",
        len(settings),
    )
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def _fmt(value: float, score: str) -> str:
    if value is None or math.isnan(value):
        return "-"
    if score == "steps_to_success":
        return f"{value:,.0f}"
    return f"{value:.3f}"


def _cell(summary: dict[str, Any], score: str) -> str:
    if not summary["n"]:
        return "-"
    low, high = summary["ci"]
    return f"{_fmt(summary['iqm'], score)} [{_fmt(low, score)}, {_fmt(high, score)}]"


def _markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _write_csv(path: Path, header: list[str], rows: list[list[Any]]) -> None:
    with atomic_output(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


def _csv_number(value: Any) -> Any:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else value


def summary_csv(table: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """``summary.csv``'s header and rows: each group's configuration, seeds and, per score of
    :data:`SCORES`, its IQM, interval, fractional IQM and mean."""
    fields = list(table[0]["params"]) if table else []
    header = ["configuration", *fields, "n_seeds", "seeds", "seed_set", "succeeded"]
    for s in SCORES:
        header += [f"{s}_iqm", f"{s}_ci_low", f"{s}_ci_high", f"{s}_iqm_fractional", f"{s}_mean"]
    rows = []
    for row in table:
        line: list[Any] = [
            row["label"],
            *(row["params"][k] for k in fields),
            len(row["seeds"]),
            " ".join(map(str, row["seeds"])),
            row["seed_set"],
            row["succeeded"],
        ]
        for s in SCORES:
            sc = row["scores"][s]
            line += [
                _csv_number(sc["iqm"]),
                _csv_number(sc["ci"][0]),
                _csv_number(sc["ci"][1]),
                _csv_number(sc["iqm_fractional"]),
                _csv_number(sc["mean"]),
            ]
        rows.append(line)
    return header, rows


def aggregate_csv(aggregate: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """``aggregate.csv``'s header and rows: the scores of :data:`AGGREGATED` across tasks."""
    header = ["configuration", "tasks", "runs", "seed_set"]
    for s in AGGREGATED:
        header += [f"{s}_iqm", f"{s}_ci_low", f"{s}_ci_high", f"{s}_iqm_fractional"]
    rows = [
        [
            a["label"],
            " ".join(a["tasks"]),
            a["runs"],
            a["seed_set"],
            *(
                _csv_number(x)
                for s in AGGREGATED
                for x in (
                    a["scores"][s]["iqm"],
                    *a["scores"][s]["ci"],
                    a["scores"][s]["iqm_fractional"],
                )
            ),
        ]
        for a in aggregate
    ]
    return header, rows


def vqa_csv(vqa: list[dict[str, Any]]) -> tuple[list[str], list[list[Any]]]:
    """``vqa.csv``'s header and rows: the learned answers' scores and their intrinsic reward
    against the oracle's."""
    header = ["configuration", "oracle_configuration"]
    header += [f"{s}_{x}" for s in VQA_SCORES for x in ("iqm", "ci_low", "ci_high")]
    header += [f"{k}_{x}" for k in VQA_REWARD for x in ("learned", "oracle", "ratio")]
    rows = [
        [
            v["label"],
            v["oracle"] or "",
            *(
                _csv_number(x)
                for s in VQA_SCORES
                for x in (v["scores"][s]["iqm"], *v["scores"][s]["ci"])
            ),
            *(_csv_number(v[k][x]) for k in VQA_REWARD for x in ("learned", "oracle", "ratio")),
        ]
        for v in vqa
    ]
    return header, rows


def write_tables(
    out: Path,
    table: list[dict[str, Any]],
    aggregate: list[dict[str, Any]],
    vqa: list[dict[str, Any]],
) -> list[Path]:
    """The report's CSV tables in ``out``: the groups' scores (``summary.csv``), and where there
    are rows, the aggregate over settings (``aggregate.csv``) and the learned answers against
    the oracle (``vqa.csv``).

    Returns:
        The files written.
    """
    tables = [("summary.csv", summary_csv(table))]
    if aggregate:
        tables.append(("aggregate.csv", aggregate_csv(aggregate)))
    if vqa:
        tables.append(("vqa.csv", vqa_csv(vqa)))
    for name, (header, rows) in tables:
        _write_csv(out / name, header, rows)
    return [out / name for name, _ in tables]


def write_blocks(out: Path, blocks: dict[str, Any]) -> Path:
    """``blocks.csv``: one row per run and block (its first and last step, its success rate)."""
    steps = blocks["steps"]
    rows = [
        [
            b["configuration"],
            b["seed"],
            b["run"],
            i + 1,
            i * steps + 1,
            (i + 1) * steps,
            _csv_number(v),
        ]
        for b in blocks["runs"]
        for i, v in enumerate(b["success_rate"])
    ]
    path = out / "blocks.csv"
    _write_csv(
        path,
        ["configuration", "seed", "run", "block", "first_step", "last_step", "success_rate"],
        rows,
    )
    return path


def _percent(value: float) -> str:
    return "-" if math.isnan(value) else f"{100 * value:.1f}"


def _intro(result: dict[str, Any]) -> list[str]:
    """The title and the paragraph saying what the cells hold."""
    return [
        f"# Sweep report: {result['preset']}",
        "",
        f"{result['runs_used']} runs from `{result['sweep']}` in {len(result['groups'])} "
        f"configurations. Cells: IQM over seeds (rliable's: the 25% trimmed mean; for 5 "
        f"seeds the mean of the middle three) [stratified bootstrap 95% CI, "
        f"{result['resamples']} resamples, seed {result['bootstrap_seed']}]; the "
        "fractional-weight IQM of earlier reports is given beside it. Seeds: 'selection' "
        f"seeds (0-{stats.HELD_OUT_FROM - 1}) chose the project's defaults, 'held-out' "
        f"seeds ({stats.HELD_OUT_FROM} and up) confirm them, 'pooled' tables hold both. "
        "Final = mean of the last "
        f"{result['last']} rollouts; AUC = mean success over training (step-weighted); "
        "steps to first success count a seed that never succeeds as its whole budget."
        + (
            f" Training time of all runs: {result['wall_s'] / 3600:.2f} h."
            if result.get("wall_s")
            else ""
        )
        + (
            f" {len(result['shared_runs'])} runs that two of the studies hold (borrowed) "
            "are counted once."
            if result.get("shared_runs")
            else ""
        ),
        "",
    ]


def _groups_section(groups: list[dict[str, Any]]) -> list[str]:
    """The main table: each configuration's scores, per-seed final success, fractional IQMs."""
    header = ["configuration", "seeds", *SCORES.values()]
    header += ["final success per seed", "fractional IQM: final, AUC"]
    rows = []
    for row in groups:
        cells = [_cell(row["scores"][s], s) for s in SCORES]
        cells[2] += f" ({row['succeeded']}/{len(row['seeds'])} succeeded)"
        final, auc = row["scores"]["final_success"], row["scores"]["auc_success"]
        per_seed = ", ".join(_fmt(v, "final_success") for v in final["values"])
        fractional = (
            f"{_fmt(final['iqm_fractional'], 'final_success')}, "
            f"{_fmt(auc['iqm_fractional'], 'auc_success')}"
        )
        seeds = f"{len(row['seeds'])} ({row['seed_set']})"
        rows.append([f"`{row['label']}`", seeds, *cells, per_seed, fractional])
    return _markdown_table(header, rows)


def _aggregate_section(aggregate: list[dict[str, Any]]) -> list[str]:
    """The scores across tasks (none without an aggregate)."""
    if not aggregate:
        return []
    rows = [
        [
            f"`{a['label']}`",
            ", ".join(a["tasks"]),
            f"{a['runs']} ({a['seed_set']})",
            *(_cell(a["scores"][s], s) for s in AGGREGATED),
        ]
        for a in aggregate
    ]
    return [
        "",
        "## Across tasks (IQM over all runs, bootstrap stratified by task)",
        "",
        *_markdown_table(["setting", "tasks", "runs", *(SCORES[s] for s in AGGREGATED)], rows),
    ]


def _compared(improvement: list[dict[str, Any]]) -> str:
    """The compared values of the probability of improvement (``method=ane``)."""
    first = improvement[0]
    return f"{first['field']}={first['value']}" if "," not in first["field"] else first["value"]


def _by_comparison(improvement: list[dict[str, Any]]) -> list[list[dict[str, Any]]]:
    """The rows of each comparison of a report (those with one ``field`` and ``value``), in
    order."""
    tables: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in improvement:
        tables.setdefault((row["field"], row["value"]), []).append(row)
    return list(tables.values())


def _improvement_section(improvement: list[dict[str, Any]]) -> list[str]:
    """The probability of improvement of each comparison's values (none without rows)."""
    lines = []
    for rows in _by_comparison(improvement):
        lines += [
            "",
            f"## Probability of improvement of {_compared(rows)}",
            *_improvement_table(rows),
        ]
    return lines


def _improvement_table(improvement: list[dict[str, Any]]) -> list[str]:
    """What the probability of improvement means, and its table."""
    compared = _compared(improvement)
    rows = [
        [
            i["setting"],
            f"`{i['rest']}`",
            i["baseline"],
            i["seed_set"],
            *(
                f"{i['scores'][s]['p']:.2f} [{i['scores'][s]['ci'][0]:.2f}, "
                f"{i['scores'][s]['ci'][1]:.2f}]"
                for s in AGGREGATED
            ),
            " / ".join(stats.verdict(i["scores"][s]["ci"]) for s in AGGREGATED),
        ]
        for i in improvement
    ]
    header = ["setting", "other fields", "baseline", "seeds", *(SCORES[s] for s in AGGREGATED)]
    header.append("verdict (" + " / ".join(SCORES[s] for s in AGGREGATED) + ")")
    return [
        "",
        f"P(a random run with {compared} scores higher than a "
        "random run with the baseline value, every other field equal; ties count "
        "half) [bootstrap 95% CI]; 0.5 is no difference. 'all' averages the "
        f"settings. Verdict: {compared} is 'higher' where the interval lies above 0.5, "
        "'lower' where it lies below, else 'inconclusive'.",
        "",
        *_markdown_table(header, rows),
    ]


def _held_out_section(held_out: dict[str, Any] | None) -> list[str]:
    """The main table and the probability of improvement on the held-out seeds alone (none
    where no configuration pools them with selection seeds)."""
    if not held_out:
        return []
    improvement = held_out["improvement"]
    return [
        "",
        f"## Held-out seeds alone (from seed {stats.HELD_OUT_FROM})",
        "",
        "The tables above pool the selection seeds, which chose the project's defaults, with "
        "the held-out ones; here is each configuration on its held-out seeds only (a "
        "confirmation's primary analysis), and the probability of improvement on them.",
        "",
        *_groups_section(held_out["groups"]),
        *(
            line
            for rows in _by_comparison(improvement)
            for line in [
                "",
                f"### Probability of improvement of {_compared(rows)}",
                *_improvement_table(rows),
            ]
        ),
    ]


def _blocks_section(blocks: dict[str, Any] | None) -> list[str]:
    """Each run's success rate per block of steps (none without blocks)."""
    if not blocks:
        return []
    rows = [
        [
            f"`{b['configuration']}`",
            str(b["seed"]),
            ", ".join(_percent(v) for v in b["success_rate"]),
        ]
        for b in blocks["runs"]
    ]
    return [
        "",
        f"## Success rate per block of {blocks['steps']:,} steps (%)",
        "",
        "Each run's success rate in blocks 1, 2, ... of its steps (the mean of its "
        "curve's points that end in the block; the steps past the last whole block "
        "count in it).",
        "",
        *_markdown_table(["configuration", "seed", "success rate per block"], rows),
    ]


def _reference_section(reference: list[dict[str, Any]]) -> list[str]:
    """The reference policies' success per episode (none without a reference)."""
    if not reference:
        return []
    return [
        "",
        "## Reference policies (success per episode, ane reference)",
        "",
        *_markdown_table(
            ["setting", "policy", "success per episode"],
            [[r["setting"], r["policy"], f"{r['success_rate']:.4f}"] for r in reference],
        ),
    ]


def _vqa_section(vqa: list[dict[str, Any]]) -> list[str]:
    """Learned or noisy answers: their quality and intrinsic reward against exact answers' (none
    without)."""
    if not vqa:
        return []
    rows = []
    for v in vqa:
        reward = [
            f"{_fmt(v[k]['learned'], k)} / {_fmt(v[k]['oracle'], k)} (x{_fmt(v[k]['ratio'], k)})"
            for k in VQA_REWARD
        ]
        seeds = f"{len(v['seeds'])} ({v['seed_set']})"
        rows.append(
            [f"`{v['label']}`", seeds, *(_cell(v["scores"][s], s) for s in VQA_SCORES), *reward]
        )
    header = ["configuration", "seeds", *VQA_SCORES.values()]
    header += ["flips/step these / exact", "raw int. reward these / exact"]
    return [
        "",
        "## Learned or noisy answers",
        "",
        "Answer quality against the ground truth (IQM over seeds [95% CI]) of the "
        "configurations whose answers are learned or made noisy, and their intrinsic reward "
        "against the same configuration with exact ground-truth answers (means over "
        "rollouts and seeds; ratio = these / exact).",
        "",
        *_markdown_table(header, rows),
    ]


def _mechanism_section(table: dict[str, Any] | None) -> list[str]:
    """Solving against failing runs (:func:`~curiosity.experiments.mechanism.mechanism_table`;
    none without it)."""
    if not table:
        return []
    window = table["window"]

    def cell(m: dict[str, float]) -> str:
        if math.isnan(m["mean"]):
            return "-"
        return f"{m['mean']:.3f} [{m['low']:.3f}, {m['high']:.3f}]"

    header = ["configuration", "outcome", "seeds", *MECHANISM_METRICS.values()]
    rows = [
        [
            f"`{r['configuration']}`",
            r["outcome"],
            f"{len(r['seeds'])} ({r['seed_set']}): {', '.join(str(s) for s in r['seeds'])}",
            *(cell(r["metrics"][k]) for k in MECHANISM_METRICS),
        ]
        for r in table["rows"]
    ]
    lines = [
        "",
        f"## Mechanism: solving against failing runs (last {window:,} steps)",
        "",
        f"Runs that log answer flips, split by final success (solving: at least {SOLVED}); each "
        f"cell is the mean over the runs of their mean over the last {window:,} steps of the "
        "curves, [smallest run, largest run]. Described, not tested.",
        "",
        *_markdown_table(header, rows),
    ]
    if table["left_out"]:
        lines += [
            "",
            "Left out (Ask & Explore runs trained before these curves were logged): "
            + "; ".join(
                f"`{x['configuration']}` {x['runs']} run{'s' if x['runs'] > 1 else ''}"
                for x in table["left_out"]
            )
            + ".",
        ]
    return lines


def _problems_section(problems: list[dict[str, str]]) -> list[str]:
    """The runs left out or incomplete, and what is wrong with each (none without)."""
    if not problems:
        return []
    lines = ["", f"## Left out or incomplete ({len(problems)})", ""]
    return lines + [f"* `{p['run']}`: {p['problem']}" for p in problems]


def summary_markdown(result: dict[str, Any], files: list[str]) -> str:
    """``summary.md`` of a report: its tables in Markdown, from the report's content
    (``report.json``) and the names of the files it wrote."""
    lines = [
        *_intro(result),
        *_groups_section(result["groups"]),
        *_aggregate_section(result["aggregate"]),
        *_improvement_section(result["improvement"]),
        *_held_out_section(result.get("held_out")),
        *_blocks_section(result.get("blocks")),
        *_mechanism_section(result.get("mechanism")),
        *_reference_section(result["reference"]),
        *_vqa_section(result["vqa"]),
        *_problems_section(result["problems"]),
    ]
    lines += ["", "## Files", ""] + [f"* `{f}`" for f in files] + [""]
    return "\n".join(lines)
