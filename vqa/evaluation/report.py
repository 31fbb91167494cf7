"""The readable table and the plot of an ``ane eval-vqa`` report."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from curiosity.world import RELATION_MAX_DISTANCE, RELATION_MIN_COSINE


def _f(x: Any, digits: int = 4) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def format_report(report: dict[str, Any]) -> str:
    """The report as a plain-text table."""
    sections = (
        _accuracy_lines(report),
        _flip_lines(report["flip"]),
        _position_lines(report.get("positions")),
        _confusion_lines(report["confusion"]),
        _relation_lines(report["accuracy"]),
        _boundary_lines(report["boundary"]),
        _timing_lines(report["timing"]),
    )
    return "\n".join(line for section in sections for line in section) + "\n"


def _accuracy_lines(report: dict[str, Any]) -> list[str]:
    """The header and the accuracy table."""
    acc = report["accuracy"]
    lines = [
        f"{report['checkpoint']} on {report['data']} ({report['split']} split): "
        f"{report['frames']} frames, {report['rows']} rows, {report['transitions']} transitions"
        + (
            ", answers from the predicted positions (question executor)"
            if report.get("executor") == "positions"
            else ""
        ),
        "",
        f"{'accuracy':<22}{'acc':>8}{'n':>9}{'majority':>10}",
        f"{'overall':<22}{_f(acc['overall']['acc']):>8}{acc['overall']['n']:>9}"
        f"{_f(acc['majority_baseline']):>10}",
    ]
    for name, row in acc["per_family"].items():
        lines.append(f"{name:<22}{_f(row['acc']):>8}{row['n']:>9}{_f(row['majority_acc']):>10}")
    for name, row in acc.get("heldout", {}).items():
        lines.append(f"{name + ' triples':<22}{_f(row['acc']):>8}{row['n']:>9}")
    return lines


def _flip_lines(flip: dict[str, Any]) -> list[str]:
    """The flip-detection table."""
    lines = [
        "",
        f"{'flip detection':<22}{'prec':>8}{'recall':>8}{'F1':>8}{'tp':>7}{'fp':>7}"
        f"{'fn':>7}{'tn':>8}{'true-rate':>10}",
    ]
    flips = {"overall": flip["overall"], **flip["per_family"]}
    for name, row in flips.items():
        lines.append(
            f"{name:<22}{_f(row['precision']):>8}{_f(row['recall']):>8}"
            f"{_f(row['f1']):>8}{row['tp']:>7}{row['fp']:>7}{row['fn']:>7}{row['tn']:>8}"
            f"{_f(row['true_rate'], 3):>10}"
        )
    lines.append(
        f"false flips per transition: {_f(flip['false_flips_per_transition'])}"
        f"; flip errors with a pair near a threshold (t or t+1): "
        f"{_f(flip['errors_near_any'], 3)} "
        f"(all transitions: {_f(flip['transitions_near_any'], 3)})"
    )
    return lines


def _position_lines(located: dict[str, Any] | None) -> list[str]:
    """The position head's error, if the model has one."""
    if not located:
        return []
    line = (
        f"position error of the head over {located['frames']} frames (cm): mean "
        f"{located['mean_cm']:.3f}, median {located['median_cm']:.3f}, p99 "
        f"{located['p99_cm']:.3f}"
    )
    if "coarse" in located:
        line += f" (refined; before the refiner: mean {located['coarse']['mean_cm']:.3f})"
    return [line]


def _confusion_lines(confusion: dict[str, Any]) -> list[str]:
    """The confusion table."""
    lines = ["", f"{'confusion (yes = +)':<22}{'tp':>8}{'fp':>8}{'fn':>8}{'tn':>8}"]
    confusions = {"overall": confusion["overall"], **confusion["per_family"]}
    for name, c in confusions.items():
        lines.append(f"{name:<22}{c['tp']:>8}{c['fp']:>8}{c['fn']:>8}{c['tn']:>8}")
    return lines


def _relation_lines(acc: dict[str, Any]) -> list[str]:
    """Accuracy per relation set and per one-hop colour pair."""
    from curiosity.lang.scene import COLORS

    lines: list[str] = []
    for family, rels in acc["per_relation"].items():
        lines += [
            "",
            f"per relation ({family}): "
            + ", ".join(f"{k} {_f(v['acc'])} ({v['n']})" for k, v in rels.items()),
        ]
    for family, pairs in acc["per_colour_pair"].items():
        lines += [
            "",
            f"per colour pair ({family}; rows: anchor, columns: target)",
            f"{'':<8}" + "".join(f"{c:>8}" for c in COLORS),
        ]
        for a in COLORS:
            cells = [pairs.get(f"{a}/{t}", {}).get("acc") for t in COLORS]
            lines.append(f"{a:<8}" + "".join(f"{_f(x, 3):>8}" for x in cells))
    return lines


def _boundary_lines(near: dict[str, Any]) -> list[str]:
    """The errors near a threshold, and accuracy by margin."""
    lines = [
        "",
        f"errors near a threshold (|dist-{RELATION_MAX_DISTANCE}| < "
        f"{near['near_distance']} or |cos-{RELATION_MIN_COSINE}| < {near['near_cosine']}; "
        "margin = distance to the relation region's edge, metres)",
        f"{'family':<12}{'errors':>7}{'near-d':>8}{'near-a':>8}{'near':>7}{'rows-near':>10}"
        f"{'acc-near':>9}{'acc-far':>9}{'err m<.02':>10}{'rows m<.02':>11}",
    ]
    for family, b in near["per_family"].items():
        lines.append(
            f"{family:<12}{b['errors']:>7}{_f(b['errors_near_distance'], 3):>8}"
            f"{_f(b['errors_near_angle'], 3):>8}{_f(b['errors_near_any'], 3):>7}"
            f"{_f(b['rows_near_any'], 3):>10}{_f(b['acc_near']):>9}{_f(b['acc_far']):>9}"
            f"{_f(b['errors_margin_below_0.02'], 3):>10}"
            f"{_f(b['rows_margin_below_0.02'], 3):>11}"
        )
    lines += [
        "",
        "accuracy by margin (metres): "
        + "  ".join(
            f"[{b['lo']},{b['hi'] if b['hi'] is not None else 'inf'})"
            for b in next(iter(near["per_family"].values()))["margin_bins"]
        ),
    ]
    for family, b in near["per_family"].items():
        lines.append(
            f"{family:<12}" + "  ".join(f"{_f(x['acc'], 3)} ({x['n']})" for x in b["margin_bins"])
        )
    return lines


def _timing_lines(t: dict[str, Any]) -> list[str]:
    """How long it took."""
    return [
        "",
        f"{t['questions_answered']} answers in {t['seconds']} s "
        f"({t['answers_per_s']:.0f}/s, {t['threads']} threads)",
    ]


def plot_report(report: dict[str, Any], path: str | Path) -> None:
    """PNG: one-hop accuracy per colour pair, accuracy per relation, accuracy by margin."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    acc = report["accuracy"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    _plot_colour_pairs(fig, axes[0], acc["per_colour_pair"].get("one_hop"))
    _plot_relations(axes[1], acc["per_relation"])
    _plot_margins(axes[2], report["boundary"]["per_family"])
    overall = acc["overall"]["acc"]
    fig.suptitle(
        f"{Path(report['checkpoint']).parent.name or report['checkpoint']} on "
        f"{Path(report['data']).name} ({report['split']}): accuracy {overall:.4f}, "
        f"flip F1 {report['flip']['overall']['f1']}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100, format="png")
    plt.close(fig)


def _plot_colour_pairs(fig: Any, ax: Any, pairs: dict[str, Any] | None) -> None:
    """One-hop accuracy per (anchor, target) colour pair, as a grid."""
    import numpy as np

    from curiosity.lang.scene import COLORS

    if pairs:
        grid = np.full((len(COLORS), len(COLORS)), np.nan)
        for i, a in enumerate(COLORS):
            for j, t in enumerate(COLORS):
                cell = pairs.get(f"{a}/{t}")
                if cell and cell["acc"] is not None:
                    grid[i, j] = cell["acc"]
        image = ax.imshow(
            grid, vmin=np.nanmin(grid) if np.isfinite(grid).any() else 0, vmax=1, cmap="viridis"
        )
        for i in range(len(COLORS)):
            for j in range(len(COLORS)):
                if np.isfinite(grid[i, j]):
                    ax.text(
                        j,
                        i,
                        f"{grid[i, j]:.3f}",
                        ha="center",
                        va="center",
                        fontsize=8,
                        color="white",
                    )
        ax.set_xticks(range(len(COLORS)), COLORS)
        ax.set_yticks(range(len(COLORS)), COLORS)
        ax.set_xlabel("target colour")
        ax.set_ylabel("anchor colour")
        fig.colorbar(image, ax=ax, fraction=0.046)
    ax.set_title("one-hop accuracy per colour pair")


def _plot_relations(ax: Any, per_relation: dict[str, Any]) -> None:
    """Accuracy per relation set and family, as bars."""
    labels, values = [], []
    for family, rels in per_relation.items():
        for rel, row in rels.items():
            labels.append(f"{family.split('_')[0]}:{rel}")
            values.append(row["acc"] or 0.0)
    ax.barh(range(len(values)), values, color="tab:blue")
    ax.set_yticks(range(len(values)), labels, fontsize=7)
    ax.set_xlim(max(0.0, min(values, default=0.5) - 0.05), 1.0)
    ax.invert_yaxis()
    ax.set_title("accuracy per relation set")


def _plot_margins(ax: Any, per_family: dict[str, Any]) -> None:
    """Accuracy against the margin to the relation threshold, one line per family."""
    import numpy as np

    for family, b in per_family.items():
        bins = b["margin_bins"]
        ax.plot(
            range(len(bins)),
            [x["acc"] if x["acc"] is not None else np.nan for x in bins],
            marker="o",
            label=family,
        )
        ax.set_xticks(
            range(len(bins)),
            [f"<{x['hi']}" if x["hi"] is not None else f">={x['lo']}" for x in bins],
        )
    ax.set_xlabel("margin: distance to the relation region's edge (m)")
    ax.set_ylabel("accuracy")
    ax.legend()
    ax.grid(alpha=0.3)
    ax.set_title("accuracy vs distance to the threshold")
