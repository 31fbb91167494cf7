"""``ane report``: learning curves and summary statistics of a sweep directory.

Every run directory under the sweep (those of its manifest and any other holding a run's files)
is read; a missing, unfinished or corrupt run is listed with what is wrong and left out, never
fatal. Runs are grouped by configuration (every config field but the seed and the operational
ones: threads, device, vec_env, checkpoint_every) and each group gets:

* learning curves of the success rate and the extrinsic return against timesteps: the mean over
  seeds and a bootstrap 95% band of that mean (``curves_*.png``, one panel per task);
* per-seed scores, summarised by their IQM and a bootstrap 95% interval of the IQM: the final
  success rate (mean of the last K rollouts), the area under the success curve (the mean
  success rate over training, each rollout weighted by its steps: 0-1), the steps to the first
  rollout with a success (a seed that never succeeds counts as its whole budget, a lower bound;
  the table says how many succeeded) and the final extrinsic return;
* with several tasks, the success scores of each method/setting across tasks: IQM over all runs
  with a bootstrap stratified by task (rliable's aggregate);
* for runs with learned answers: answer accuracy, flip precision and recall, and their flips
  per step and raw intrinsic reward against the matching oracle-answer configuration.

Files (``--out``, default ``SWEEP/report``): ``summary.md``, ``summary.csv``, ``aggregate.csv``
(several tasks), ``vqa.csv`` (learned answers), ``curves_success_rate.png``,
``curves_ext_return.png`` and ``report.json`` (all of it, with the per-seed values).
"""

from __future__ import annotations

import csv
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.errors import CommandError
from curiosity.experiments import stats
from curiosity.experiments.manifest import read_manifest
from curiosity.experiments.naming import format_value
from curiosity.experiments.plan import OPERATIONAL
from curiosity.experiments.presets import merged_grid
from curiosity.io import atomic_output
from curiosity.training import rundir

LAST = 10
"""Rollouts averaged into the final success rate and return."""
IGNORED = ("seed", *OPERATIONAL)
CURVES = {"success_rate": "success rate", "ext_return_mean": "extrinsic return"}
SCORES = {
    "final_success": "final success rate",
    "auc_success": "success AUC",
    "steps_to_success": "steps to first success",
    "final_return": "final return",
}
AGGREGATED = ("final_success", "auc_success")
"""Scores on a common 0-1 scale, so comparable across tasks."""
IMPROVEMENT = ("method", "ane")
"""The default comparison of the probability of improvement: Ask & Explore against each other
method."""


VQA_SCORES = {"answer_accuracy": "answer accuracy", "flip_precision": "flip precision",
              "flip_recall": "flip recall"}  # fmt: skip
VQA_REWARD = ("flips_per_step", "int_reward_raw_mean")
TASK_TITLES = {"goal": "goal (dense reward)", "ordering": "ordering (sparse reward)",
               "none": "no task"}  # fmt: skip


def setting_of(config: dict[str, Any]) -> str:
    """The panel (and stratum) of a run: its task, with the rung of the ordering ladder
    (``goal``, ``ordering``, ``ordering/r3``)."""
    task = str(config.get("task"))
    rung = config.get("rung", "full")
    return f"{task}/{rung}" if task == "ordering" and rung not in (None, "full") else task


def _setting_title(setting: str, reference: dict[tuple[str, str], float]) -> str:
    task, _, rung = setting.partition("/")
    title = TASK_TITLES.get(task, task)
    if rung:
        title = f"ordering, rung {rung} (sparse reward)"
    random_rate = reference.get((setting, "random"))
    if random_rate is not None:
        title += f"; random {100 * random_rate:.2g}%"
    return title


@dataclass
class Run:
    """A readable run: its config, state and metrics (one array per column)."""

    name: str
    config: dict[str, Any]
    state: str
    metrics: dict[str, np.ndarray]
    scores: dict[str, float] = field(default_factory=dict)
    commit: str | None = None


@dataclass
class Group:
    """The runs of one configuration (all seeds)."""

    key: str
    config: dict[str, Any]
    runs: list[Run]
    label: str = ""
    params: dict[str, Any] = field(default_factory=dict)


# -- reading --------------------------------------------------------------------------------------


def _discover(sweep: Path, skip: Path) -> list[str]:
    """Names (relative paths) of the directories under ``sweep`` holding a run's files."""
    found: set[str] = set()
    for marker in (rundir.CONFIG, rundir.STATUS, rundir.METRICS):
        for path in sweep.rglob(marker):
            parent = path.parent
            rel = parent.relative_to(sweep)
            if parent == sweep or any(p.startswith(".") for p in rel.parts):
                continue
            if parent == skip or skip in parent.parents:
                continue
            if parent.name == rundir.CHECKPOINT:
                continue
            found.add(rel.as_posix())
    return sorted(found)


def _read_run(path: Path, name: str, include_unfinished: bool) -> tuple[Run | None, str | None]:
    """(run, None) or (None, what is wrong); an included unfinished run gives both."""
    if not path.is_dir():
        return None, "missing (no run directory)"
    try:
        config = rundir.read_json(path / rundir.CONFIG)
        if not isinstance(config, dict):
            raise ValueError(f"{rundir.CONFIG} is not an object")
    except (FileNotFoundError, ValueError) as error:
        return None, f"unreadable: {error}"
    try:
        status = rundir.read_json(path / rundir.STATUS)
        state = str(status.get("state", "unknown")) if isinstance(status, dict) else "unknown"
    except FileNotFoundError:
        state = "no status.json (killed, or still running)"
    except ValueError:
        state = "corrupt status.json"
    note = None
    if state != "finished":
        if not include_unfinished:
            return None, f"not finished ({state})"
        note = f"not finished ({state}), included"
    try:
        rows = rundir.read_metrics(path / rundir.METRICS)
    except FileNotFoundError:
        return None, f"no {rundir.METRICS}"
    except (OSError, ValueError, TypeError, KeyError, UnicodeDecodeError) as error:
        return None, f"corrupt {rundir.METRICS} ({type(error).__name__})"
    if not rows:
        return None, f"{rundir.METRICS} has no rows"
    if not {"timesteps", "success_rate", "ext_return_mean"} <= set(rows[0]):
        return None, f"{rundir.METRICS} lacks the timesteps, success_rate or return columns"
    metrics = {k: np.array([r.get(k, math.nan) for r in rows], dtype=float) for k in rows[0]}
    if np.isnan(metrics["timesteps"]).any() or np.any(np.diff(metrics["timesteps"]) <= 0):
        return None, f"{rundir.METRICS} has missing or unordered timesteps"
    commit = None
    try:
        meta = rundir.read_json(path / rundir.METADATA)
        commit = str(meta.get("git_commit")) if isinstance(meta, dict) else None
    except (FileNotFoundError, ValueError):
        pass
    return Run(name, config, state, metrics, commit=commit), note


def collect(sweep: Path, *, skip: Path | None = None, include_unfinished: bool = False,
            ) -> tuple[dict[str, Any], list[Run], list[dict[str, str]]]:  # fmt: skip
    """The manifest, the readable runs and the problems of a sweep directory.

    Raises:
        CommandError: Not a sweep directory (no or a corrupt ``sweep.json``).
    """
    manifest = read_manifest(sweep)
    listed = list(manifest.get("runs") or {})
    names = listed + [n for n in _discover(sweep, skip or sweep / "report") if n not in listed]
    runs: list[Run] = []
    problems: list[dict[str, str]] = []
    for name in names:
        run, problem = _read_run(sweep / name, name, include_unfinished)
        if problem:
            problems.append({"run": name, "problem": problem})
        if run is not None:
            runs.append(run)
    return manifest, runs, problems


# -- scores ---------------------------------------------------------------------------------------


def _ffill(values: np.ndarray) -> np.ndarray:
    """Carry the last known value over NaNs (rollouts in which no episode ended)."""
    out = values.astype(float).copy()
    for i in range(1, len(out)):
        if math.isnan(out[i]):
            out[i] = out[i - 1]
    return out


def _nanmean(values: np.ndarray) -> float:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(np.nanmean(values)) if len(values) else math.nan


def run_scores(metrics: dict[str, np.ndarray], last: int = LAST) -> dict[str, float]:
    """A run's scores (see the module's description); ``succeeded`` is 1.0 or 0.0."""
    t = metrics["timesteps"]
    success = metrics["success_rate"]
    filled = np.nan_to_num(_ffill(success), nan=0.0)
    steps = np.diff(np.concatenate([[0.0], t]))
    hits = np.flatnonzero(success > 0)
    return {
        "final_success": _nanmean(success[-last:]),
        "auc_success": float((filled * steps).sum() / t[-1]),
        "steps_to_success": float(t[hits[0]]) if hits.size else float(t[-1]),
        "succeeded": 1.0 if hits.size else 0.0,
        "final_return": _nanmean(metrics["ext_return_mean"][-last:]),
        **{k: _nanmean(metrics[k]) for k in (*VQA_SCORES, *VQA_REWARD) if k in metrics},
    }


def summarize(values: list[float], *, resamples: int, seed: int,
              strata: list[list[float]] | None = None) -> dict[str, Any]:  # fmt: skip
    """IQM, bootstrap 95% interval of the IQM, mean and the values (NaNs dropped)."""
    strata = strata if strata is not None else [values]
    clean = [[v for v in s if not math.isnan(v)] for s in strata]
    flat = [v for s in clean for v in s]
    if not flat:
        return {"iqm": math.nan, "ci": [math.nan, math.nan], "mean": math.nan, "n": 0,
                "values": values}  # fmt: skip
    low, high = stats.stratified_bootstrap_ci(clean, stats.iqm, resamples=resamples, seed=seed)
    return {"iqm": stats.iqm(flat), "ci": [low, high], "mean": float(np.mean(flat)),
            "n": len(flat), "values": values}  # fmt: skip


# -- grouping -------------------------------------------------------------------------------------


def _key(config: dict[str, Any]) -> str:
    return json.dumps({k: v for k, v in config.items() if k not in IGNORED}, sort_keys=True,
                      default=str)  # fmt: skip


def group_runs(runs: list[Run], grid: dict[str, list[Any]] | None = None) -> list[Group]:
    """Runs grouped by configuration, labelled by the fields that differ between groups (in the
    order of the sweep's ``grid``, then by name) and sorted by the grid's order of values."""
    grid = grid or {}
    grid_order = list(grid)
    groups: dict[str, Group] = {}
    for run in runs:
        key = _key(run.config)
        groups.setdefault(key, Group(key, {k: v for k, v in run.config.items()
                                           if k not in IGNORED}, []))  # fmt: skip
        groups[key].runs.append(run)
    found = list(groups.values())
    fields_all = sorted({k for g in found for k in g.config})
    varying = [k for k in fields_all
               if len({json.dumps(g.config.get(k), default=str) for g in found}) > 1]  # fmt: skip
    # the grid's fields name a group; other differing fields only where those do not tell two
    # groups apart (not, e.g., the goal that the task implies)
    ordered = [k for k in grid_order if k in varying]
    for k in (k for k in varying if k not in grid_order):
        if _distinct(found, ordered):
            break
        ordered.append(k)
    for g in found:
        g.params = {k: g.config.get(k) for k in ordered}
        g.label = ",".join(f"{k}={format_value(v)}" for k, v in g.params.items()) or "all"
        g.runs.sort(key=lambda r: int(r.config.get("seed", 0)))
    first_seen = {k: list(dict.fromkeys([json.dumps(v, default=str) for v in grid.get(k, [])]
                                        + [json.dumps(g.params[k], default=str) for g in found]))
                  for k in ordered}  # fmt: skip

    def sort_key(g: Group) -> list[int]:  # the values' order in the sweep's plan
        return [first_seen[k].index(json.dumps(g.params[k], default=str)) for k in ordered]

    return sorted(found, key=sort_key)


def _distinct(groups: list[Group], keys: list[str]) -> bool:
    labels = {json.dumps([g.config.get(k) for k in keys], default=str) for g in groups}
    return bool(keys) and len(labels) == len(groups)


def _without(params: dict[str, Any], *keys: str) -> str:
    rest = {k: v for k, v in params.items() if k not in keys}
    return ",".join(f"{k}={format_value(v)}" for k, v in rest.items()) or "all"


# -- curves ---------------------------------------------------------------------------------------


def group_curve(group: Group, metric: str, *, resamples: int, seed: int) -> dict[str, Any]:
    """Mean and bootstrap band over the group's seeds, on the shortest run's timesteps."""
    shortest = min(group.runs, key=lambda r: r.metrics["timesteps"][-1])
    t = shortest.metrics["timesteps"]
    rows = []
    for run in group.runs:
        values = _ffill(run.metrics.get(metric, np.full(len(run.metrics["timesteps"]), np.nan)))
        rows.append(np.interp(t, run.metrics["timesteps"], values))
    centre, low, high = stats.curve_band(np.vstack(rows), resamples=resamples, seed=seed)
    return {"timesteps": t, "mean": centre, "low": low, "high": high}


def plot_curves(groups: list[Group], metric: str, path: Path, *, title: str, resamples: int,
                seed: int, reference: dict[tuple[str, str], float] | None = None,
                ) -> Path:  # fmt: skip
    """One panel per task (and rung), one line (mean) and band (bootstrap 95%) per
    configuration, and the reference policies' success rates as horizontal lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    reference = reference or {}
    settings = list(dict.fromkeys(setting_of(g.config) for g in groups))
    fig, axes = plt.subplots(1, len(settings), figsize=(5.2 * len(settings), 3.8), squeeze=False)
    for ax, setting in zip(axes[0], settings, strict=True):
        members = [g for g in groups if setting_of(g.config) == setting]
        for i, g in enumerate(members):
            curve = group_curve(g, metric, resamples=resamples, seed=seed)
            colour = f"C{i % 10}"
            label = f"{_without(g.params, 'task', 'rung')} (n={len(g.runs)})"
            ax.plot(curve["timesteps"], curve["mean"], color=colour, label=label, lw=1.5)
            ax.fill_between(curve["timesteps"], curve["low"], curve["high"], color=colour,
                            alpha=0.2, lw=0)  # fmt: skip
        if metric == "success_rate":
            for policy, style in (("random", ":"), ("greedy", "--")):
                rate = reference.get((setting, policy))
                if rate is not None:
                    ax.axhline(rate, color="0.3", ls=style, lw=1, label=f"{policy} policy")
        ax.set_title(_setting_title(setting, reference), fontsize=10)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(CURVES[metric])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"{title}: {CURVES[metric]} (mean, bootstrap 95% band over seeds)",
                 fontsize=10)  # fmt: skip
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


# -- tables ---------------------------------------------------------------------------------------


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


# -- the report -----------------------------------------------------------------------------------


def make_report(sweep: str | Path, out: str | Path | None = None, *, last: int = LAST,
                resamples: int = stats.RESAMPLES, seed: int = 0,
                include_unfinished: bool = False, export: str | Path | None = None,
                reference: str | Path | None = None,
                improvement_of: tuple[str, str] = IMPROVEMENT) -> dict[str, Any]:  # fmt: skip
    """Read a sweep directory (or a results directory) and write its report.

    Args:
        sweep: The sweep directory (with ``sweep.json``), or a results directory (with
            ``runs.csv``: :mod:`curiosity.experiments.results`), read without its runs.
        out: Where the report goes (default ``SWEEP/report``).
        last: Rollouts averaged into the final success rate and return (sweep directories).
        resamples: Bootstrap resamples.
        seed: Seed of the bootstrap.
        include_unfinished: Also use runs that have not finished (partial curves).
        export: Also write the sweep's results directory here (runs.csv, curves.csv).
        reference: A CSV of ``ane reference`` drawn into the curves (default: ``reference.csv``
            in or beside the directory, if there is one).
        improvement_of: ``(field, value)``: the probability of improvement of the groups with
            that value over each other value of the field (default Ask & Explore over each
            other method).

    Returns:
        The report's content (also in ``report.json``), with ``files`` and ``problems``.

    Raises:
        CommandError: Not a sweep or results directory, or no usable run in it.
    """
    from curiosity.experiments import results

    sweep = Path(sweep)
    out = Path(out) if out is not None else sweep / "report"
    if last <= 0 or resamples <= 0:
        raise CommandError("--last and --resamples must be positive")
    if results.is_results_dir(sweep):
        if export is not None:
            raise CommandError(f"{sweep} is already a results directory; --export needs a sweep")
        manifest, runs = results.read_results(sweep)
        problems: list[dict[str, str]] = []
    else:
        manifest, runs, problems = collect(sweep, skip=out, include_unfinished=include_unfinished)
        if not runs:
            hint = "" if include_unfinished else " (--include-unfinished uses unfinished ones)"
            raise CommandError(f"no usable run in {sweep}: {len(problems)} runs are missing, "
                               f"unfinished or corrupt{hint}")  # fmt: skip
        for run in runs:
            run.scores = run_scores(run.metrics, last)
    refs = read_reference(_reference_path(sweep, reference))
    grid = merged_grid((manifest.get("study") or {}).get("grid") or {})
    order = [k for k in manifest.get("fields") or [] if k in grid]
    grid = {k: grid[k] for k in [*order, *(k for k in grid if k not in order)]}
    groups = group_runs(runs, grid)
    opts = {"resamples": resamples, "seed": seed}
    table = []
    for g in groups:
        scores = {s: summarize([r.scores[s] for r in g.runs], **opts) for s in SCORES}
        table.append({"label": g.label, "params": g.params, "config": g.config,
                      "seeds": [r.config.get("seed") for r in g.runs],
                      "runs": [r.name for r in g.runs],
                      "succeeded": int(sum(r.scores["succeeded"] for r in g.runs)),
                      "scores": scores})  # fmt: skip
    aggregate = _aggregate(groups, opts)
    vqa = _vqa(groups, opts)
    improvement = _improvement(groups, opts, improvement_of)
    out.mkdir(parents=True, exist_ok=True)
    title = str(manifest.get("preset", sweep.name))
    files = [plot_curves(groups, m, out / f"curves_{m.replace('_mean', '')}.png", title=title,
                         reference=refs, **opts) for m in CURVES]  # fmt: skip
    files += _write_tables(out, table, aggregate, vqa)
    wall = [float(r.metrics["wall_s"][-1]) for r in runs if len(r.metrics.get("wall_s", []))]
    result = {"sweep": str(sweep), "preset": title, "last": last, "resamples": resamples,
              "bootstrap_seed": seed, "groups": table, "aggregate": aggregate, "vqa": vqa,
              "improvement": improvement, "problems": problems, "runs_used": len(runs),
              "reference": [{"setting": k[0], "policy": k[1], "success_rate": v}
                            for k, v in refs.items()],
              "wall_s": sum(wall) if wall else None}  # fmt: skip
    md = _markdown(result, [f.name for f in files])
    with atomic_output(out / "summary.md") as tmp:
        tmp.write_text(md)
    files.append(out / "summary.md")
    if export is not None:
        from curiosity import provenance

        files += results.export_results(manifest, runs, Path(export), provenance={
            "sweep": str(sweep), "last": last, "git_commit": provenance.git_commit(),
            "versions": provenance.versions(), "problems": problems})  # fmt: skip
    result["files"] = [str(f) for f in [*files, out / "report.json"]]
    result["markdown"] = md
    rundir.write_json(out / "report.json", {k: v for k, v in result.items() if k != "markdown"})
    return result


def _reference_path(sweep: Path, given: str | Path | None) -> Path | None:
    if given is not None:
        path = Path(given)
        if not path.is_file():
            raise CommandError(f"--reference {path} does not exist")
        return path
    for candidate in (sweep / "reference.csv", sweep.parent / "reference.csv"):
        if candidate.is_file():
            return candidate
    return None


def read_reference(path: Path | None) -> dict[tuple[str, str], float]:
    """``(setting, policy) -> success per episode`` from an ``ane reference`` CSV (empty for
    None).

    Raises:
        CommandError: An unreadable CSV.
    """
    if path is None:
        return {}
    try:
        with path.open(newline="") as f:
            return {(setting_of(row), row["policy"]): float(row["success_rate"])
                    for row in csv.DictReader(f)}  # fmt: skip
    except (OSError, KeyError, ValueError, csv.Error, UnicodeDecodeError) as error:
        raise CommandError(f"{path} is not a reference CSV of ane reference: {error}") from None


def parse_improvement(text: str) -> tuple[str, str]:
    """``FIELD=VALUE`` (``method=ane``, ``gae=non-episodic``) of ``--improvement``.

    Raises:
        CommandError: Not of that form.
    """
    field_name, sep, value = text.partition("=")
    if not sep or not field_name or not value:
        raise CommandError(f"--improvement must be FIELD=VALUE (e.g. method=ane), got {text!r}")
    return field_name, value


def _improvement(groups: list[Group], opts: dict[str, Any],
                 compare: tuple[str, str] = IMPROVEMENT) -> list[dict[str, Any]]:  # fmt: skip
    """Probability of improvement of the groups with ``field == value`` over each other value of
    the field, matched on every other field, per setting and over all settings (strata), on the
    final success and the success AUC."""
    key, value = compare
    if not groups or key not in groups[0].params:
        return []
    by_rest: dict[str, dict[str, dict[str, Group]]] = {}
    for g in groups:
        rest = _without(g.params, key, "task", "rung")
        by_rest.setdefault(rest, {}).setdefault(format_value(g.params[key]), {})[
            setting_of(g.config)] = g  # fmt: skip
    rows = []
    for rest, values in by_rest.items():
        ours = values.get(value)
        if ours is None:
            continue
        for other, theirs in values.items():
            if other == value:
                continue
            common = [s for s in ours if s in theirs]
            for scope in [*([[c] for c in common]), common if len(common) > 1 else []]:
                if not scope:
                    continue
                row: dict[str, Any] = {"setting": scope[0] if len(scope) == 1 else "all",
                                       "rest": rest, "field": key, "value": value,
                                       "baseline": other, "scores": {}}  # fmt: skip
                for score in AGGREGATED:
                    pairs = [
                        (
                            [r.scores[score] for r in ours[s].runs],
                            [r.scores[score] for r in theirs[s].runs],
                        )
                        for s in scope
                    ]
                    est, low, high = stats.probability_of_improvement_ci(pairs, **opts)
                    row["scores"][score] = {"p": est, "ci": [low, high]}
                rows.append(row)
    return rows


def _aggregate(groups: list[Group], opts: dict[str, Any]) -> list[dict[str, Any]]:
    """Success scores across tasks: strata = tasks, for every setting of the other fields."""
    if not groups or "task" not in groups[0].params:
        return []
    settings: dict[str, dict[str, list[Group]]] = {}
    for g in groups:
        settings.setdefault(_without(g.params, "task", "rung"), {})[setting_of(g.config)] = [g]
    rows = []
    for label, by_task in settings.items():
        if len(by_task) < 2:
            continue
        strata = {s: [[r.scores[s] for r in gs[0].runs] for gs in by_task.values()]
                  for s in AGGREGATED}  # fmt: skip
        rows.append({"label": label, "tasks": list(by_task),
                     "runs": sum(len(gs[0].runs) for gs in by_task.values()),
                     "scores": {s: summarize([v for st in strata[s] for v in st],
                                             strata=strata[s], **opts)
                                for s in AGGREGATED}})  # fmt: skip
    return rows


def _vqa(groups: list[Group], opts: dict[str, Any]) -> list[dict[str, Any]]:
    """Learned-answer groups: answer quality, and their intrinsic reward against the oracle's."""
    rows = []
    for g in groups:
        if g.config.get("answers", "oracle") == "oracle":
            continue
        twin_config = {**g.config, "answers": "oracle", "vqa_checkpoint": None}
        twin = next((o for o in groups if o.config == twin_config), None)
        row: dict[str, Any] = {"label": g.label, "seeds": [r.config.get("seed") for r in g.runs],
                               "oracle": twin.label if twin else None,
                               "scores": {s: summarize([r.scores.get(s, math.nan) for r in g.runs],
                                                       **opts) for s in VQA_SCORES}}  # fmt: skip
        for key in VQA_REWARD:
            learned = _nanmean(np.array([r.scores.get(key, math.nan) for r in g.runs]))
            oracle = (_nanmean(np.array([r.scores.get(key, math.nan) for r in twin.runs]))
                      if twin else math.nan)  # fmt: skip
            ratio = learned / oracle if oracle and not math.isnan(oracle) else math.nan
            row[key] = {"learned": learned, "oracle": oracle, "ratio": ratio}
        rows.append(row)
    return rows


def _write_tables(out: Path, table: list[dict[str, Any]], aggregate: list[dict[str, Any]],
                  vqa: list[dict[str, Any]]) -> list[Path]:  # fmt: skip
    fields = list(table[0]["params"]) if table else []
    header = ["configuration", *fields, "n_seeds", "seeds", "succeeded"]
    for s in SCORES:
        header += [f"{s}_iqm", f"{s}_ci_low", f"{s}_ci_high", f"{s}_mean"]
    rows = []
    for row in table:
        line: list[Any] = [row["label"], *(row["params"][k] for k in fields), len(row["seeds"]),
                           " ".join(map(str, row["seeds"])), row["succeeded"]]  # fmt: skip
        for s in SCORES:
            sc = row["scores"][s]
            line += [_csv_number(sc["iqm"]), _csv_number(sc["ci"][0]), _csv_number(sc["ci"][1]),
                     _csv_number(sc["mean"])]  # fmt: skip
        rows.append(line)
    _write_csv(out / "summary.csv", header, rows)
    files = [out / "summary.csv"]
    if aggregate:
        header = ["configuration", "tasks", "runs"]
        for s in AGGREGATED:
            header += [f"{s}_iqm", f"{s}_ci_low", f"{s}_ci_high"]
        rows = [[a["label"], " ".join(a["tasks"]), a["runs"],
                 *(_csv_number(x) for s in AGGREGATED
                   for x in (a["scores"][s]["iqm"], *a["scores"][s]["ci"]))]
                for a in aggregate]  # fmt: skip
        _write_csv(out / "aggregate.csv", header, rows)
        files.append(out / "aggregate.csv")
    if vqa:
        header = ["configuration", "oracle_configuration"]
        header += [f"{s}_{x}" for s in VQA_SCORES for x in ("iqm", "ci_low", "ci_high")]
        header += [f"{k}_{x}" for k in VQA_REWARD for x in ("learned", "oracle", "ratio")]
        rows = [[v["label"], v["oracle"] or "",
                 *(_csv_number(x) for s in VQA_SCORES
                   for x in (v["scores"][s]["iqm"], *v["scores"][s]["ci"])),
                 *(_csv_number(v[k][x]) for k in VQA_REWARD
                   for x in ("learned", "oracle", "ratio"))]
                for v in vqa]  # fmt: skip
        _write_csv(out / "vqa.csv", header, rows)
        files.append(out / "vqa.csv")
    return files


def _markdown(result: dict[str, Any], files: list[str]) -> str:
    lines = [f"# Sweep report: {result['preset']}", "",
             f"{result['runs_used']} runs from `{result['sweep']}` in {len(result['groups'])} "
             f"configurations. Cells: IQM over seeds [bootstrap 95% CI, {result['resamples']} "
             f"resamples, seed {result['bootstrap_seed']}]. Final = mean of the last "
             f"{result['last']} rollouts; AUC = mean success over training (step-weighted); "
             "steps to first success count a seed that never succeeds as its whole budget."
             + (f" Training time of all runs: {result['wall_s'] / 3600:.2f} h."
                if result.get("wall_s") else ""),
             ""]  # fmt: skip
    header = ["configuration", "seeds", *SCORES.values()]
    rows = []
    for row in result["groups"]:
        cells = [_cell(row["scores"][s], s) for s in SCORES]
        cells[2] += f" ({row['succeeded']}/{len(row['seeds'])} succeeded)"
        rows.append([f"`{row['label']}`", str(len(row["seeds"])), *cells])
    lines += _markdown_table(header, rows)
    if result["aggregate"]:
        lines += ["", "## Across tasks (IQM over all runs, bootstrap stratified by task)", ""]
        rows = [[f"`{a['label']}`", ", ".join(a["tasks"]), str(a["runs"]),
                 *(_cell(a["scores"][s], s) for s in AGGREGATED)]
                for a in result["aggregate"]]  # fmt: skip
        lines += _markdown_table(["setting", "tasks", "runs", *(SCORES[s] for s in AGGREGATED)],
                                 rows)  # fmt: skip
    if result["improvement"]:
        first = result["improvement"][0]
        lines += ["", f"## Probability of improvement of {first['field']}={first['value']}", "",
                  f"P(a random run with {first['field']}={first['value']} scores higher than a "
                  "random run with the baseline value, every other field equal; ties count "
                  "half) [bootstrap 95% CI]; 0.5 is no difference. 'all' averages the "
                  "settings.", ""]  # fmt: skip
        rows = [[i["setting"], f"`{i['rest']}`", i["baseline"],
                 *(f"{i['scores'][s]['p']:.2f} [{i['scores'][s]['ci'][0]:.2f}, "
                   f"{i['scores'][s]['ci'][1]:.2f}]" for s in AGGREGATED)]
                for i in result["improvement"]]  # fmt: skip
        lines += _markdown_table(["setting", "other fields", "baseline",
                                  *(SCORES[s] for s in AGGREGATED)], rows)  # fmt: skip
    if result["reference"]:
        lines += ["", "## Reference policies (success per episode, ane reference)", ""]
        lines += _markdown_table(["setting", "policy", "success per episode"],
                                 [[r["setting"], r["policy"], f"{r['success_rate']:.4f}"]
                                  for r in result["reference"]])  # fmt: skip
    if result["vqa"]:
        lines += ["", "## Learned answers", "",
                  "Answer quality against the ground truth (IQM over seeds [95% CI]) and the "
                  "intrinsic reward against the same configuration with oracle answers (means "
                  "over rollouts and seeds; ratio = learned / oracle).", ""]  # fmt: skip
        rows = []
        for v in result["vqa"]:
            reward = [f"{_fmt(v[k]['learned'], k)} / {_fmt(v[k]['oracle'], k)} "
                      f"(x{_fmt(v[k]['ratio'], k)})" for k in VQA_REWARD]  # fmt: skip
            rows.append([f"`{v['label']}`", str(len(v["seeds"])),
                         *(_cell(v["scores"][s], s) for s in VQA_SCORES), *reward])  # fmt: skip
        lines += _markdown_table(["configuration", "seeds", *VQA_SCORES.values(),
                                  "flips/step learned / oracle",
                                  "raw int. reward learned / oracle"], rows)  # fmt: skip
    if result["problems"]:
        lines += ["", f"## Left out or incomplete ({len(result['problems'])})", ""]
        lines += [f"* `{p['run']}`: {p['problem']}" for p in result["problems"]]
    lines += ["", "## Files", ""] + [f"* `{f}`" for f in files] + [""]
    return "\n".join(lines)
