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

The work is split by stage: :mod:`~curiosity.experiments.reading` (runs and reference rows),
:mod:`~curiosity.experiments.scoring` (scores, groups, statistics) and
:mod:`~curiosity.experiments.rendering` (figures and tables); this module puts them together.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from curiosity.errors import CommandError
from curiosity.experiments import stats
from curiosity.experiments.presets import merged_grid
from curiosity.experiments.reading import (
    LAST,
    Group,
    Run,
    _reference_path,
    collect,
    read_reference,
    setting_of,
)
from curiosity.experiments.rendering import CURVES, _markdown, _write_tables, plot_curves
from curiosity.experiments.scoring import (
    IMPROVEMENT,
    SCORES,
    _aggregate,
    _improvement,
    _vqa,
    group_runs,
    parse_improvement,
    run_scores,
    summarize,
)
from curiosity.io import atomic_output
from curiosity.training import rundir

__all__ = ["Group", "Run", "collect", "group_runs", "make_report", "parse_improvement",
           "read_reference", "run_scores", "setting_of", "summarize"]  # fmt: skip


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
        for run in runs:  # kept runs come with the scores of their export
            run.scores = run.scores or run_scores(run.metrics, last)
    refs = read_reference(_reference_path(sweep, reference))
    grid = merged_grid((manifest.get("study") or {}).get("grid") or {})
    order = [k for k in manifest.get("fields") or [] if k in grid]
    grid = {k: grid[k] for k in [*order, *(k for k in grid if k not in order)]}
    groups = group_runs(runs, grid)
    opts: dict[str, Any] = {"resamples": resamples, "seed": seed}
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
