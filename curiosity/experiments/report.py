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
* for runs with learned or noisy answers: answer accuracy, flip precision and recall, and their
  flips per step and raw intrinsic reward against the matching exact-answer configuration;
* performance profiles of the final success (``profiles_final_success.png``): per task, the
  fraction of each configuration's runs whose final success exceeds τ, with a bootstrap band;
* every table says which seeds it holds: selection (0-4), held-out (5 and up) or pooled
  (:func:`~curiosity.experiments.stats.seed_set`);
* with ``blocks``, each run's success rate in each block of that many steps (how fast, seed by
  seed: :func:`~curiosity.experiments.scoring.block_success`);
* for runs that log answer flips and the spheres' geometry, solving against failing runs of each
  configuration over their last 10⁵ steps, a table and a figure
  (:mod:`~curiosity.experiments.mechanism`).

Files (``--out``, default ``SWEEP/report``): ``summary.md``, ``summary.csv``, ``aggregate.csv``
(several tasks), ``vqa.csv`` (learned or noisy answers), ``blocks.csv`` (with ``blocks``),
``curves_success_rate.png``, ``curves_ext_return.png``, ``profiles_final_success.png``,
``mechanism.png`` (runs with the mechanism curves) and ``report.json`` (all of it, with the
per-seed values).

The work is split by stage: :mod:`~curiosity.experiments.reading` (runs and reference rows),
:mod:`~curiosity.experiments.scoring` (scores, groups, statistics) and
:mod:`~curiosity.experiments.rendering` (figures and tables); this module puts them together.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from curiosity import provenance
from curiosity.errors import CommandError
from curiosity.experiments import results, stats
from curiosity.experiments.mechanism import mechanism_table, plot_mechanism
from curiosity.experiments.naming import (
    Comparison,
    Comparisons,
    as_comparisons,
    parse_improvement,
    parse_improvements,
)
from curiosity.experiments.paths import portable_path, shown_path
from curiosity.experiments.plan import comparable
from curiosity.experiments.presets import PRESETS, is_blocks, merged_grid
from curiosity.experiments.reading import collect, read_reference, reference_path
from curiosity.experiments.records import LAST, Group, Run, setting_of
from curiosity.experiments.rendering import (
    CURVES,
    plot_curves,
    plot_profiles,
    summary_markdown,
    write_blocks,
    write_tables,
)
from curiosity.experiments.scoring import (
    IMPROVEMENT,
    aggregate_rows,
    block_table,
    group_rows,
    group_runs,
    held_out_groups,
    improvement_rows,
    run_scores,
    summarize,
    vqa_rows,
)
from curiosity.io import atomic_output
from curiosity.training import rundir

__all__ = [
    "Group",
    "ReportOptions",
    "Run",
    "collect",
    "group_runs",
    "make_report",
    "parse_improvement",
    "parse_improvements",
    "read_reference",
    "report_content",
    "report_grid",
    "run_scores",
    "setting_of",
    "study_blocks",
    "study_improvements",
    "summarize",
]


Loaded = tuple[dict[str, Any], list[Run], list[dict[str, str]]]
"""A directory's manifest (or study), scored runs and problems."""


@dataclass(frozen=True)
class ReportOptions:
    """How :func:`make_report` reads, scores and tabulates the runs (``ane report``'s flags, one
    per field).

    Attributes:
        last: Rollouts averaged into the final scores (the final success rate and return of a
            sweep directory's runs).
        resamples: Bootstrap resamples.
        seed: Bootstrap seed.
        export: Also write the sweep's results directory here (``runs.csv``, ``curves.csv``
            and ``study.json``).
        reference: A CSV of ``ane reference`` drawn into the curves (None: ``reference.csv``
            in or beside the directory, if there is one).
        improvement: ``(field, value)``: the probability of improvement of the groups with
            that value over each other value of the field (None: the comparison the study
            names, :func:`study_improvements`; Ask & Explore over each other method for most).
            Or ``((field, value), ...)``: the groups with all those values over every other
            combination of those fields' values, e.g. ``method=ane,questions_per_step=8``
            against each other method and each other n (with several directories: an option
            measured in one study against the baselines of another). Or a tuple of such
            comparisons: a table for each, in order.
        blocks: Also give each run's success rate in each block of this many steps
            (``blocks.csv`` and a table in ``summary.md``; None: the study's own,
            :func:`study_blocks`: 10⁵ for ``sparsity`` and ``sparsity-long``, none for the
            others).
        include_unfinished: Also use runs that have not finished (partial curves).
    """

    last: int = LAST
    resamples: int = stats.RESAMPLES
    seed: int = 0
    export: str | Path | None = None
    reference: str | Path | None = None
    improvement: tuple[str, str] | Comparison | Comparisons | None = None
    blocks: int | None = None
    include_unfinished: bool = False

    @property
    def bootstrap(self) -> dict[str, Any]:
        """The keyword arguments of the statistics (:func:`summarize`): resamples and seed."""
        return {"resamples": self.resamples, "seed": self.seed}


def _load(path: Path, out: Path, options: ReportOptions) -> Loaded:
    """The manifest (or study), the scored runs and the problems of one directory.

    Raises:
        CommandError: A results directory with ``export``, or no usable run in a sweep.
    """
    if results.is_results_dir(path):
        if options.export is not None:
            raise CommandError(f"{path} is already a results directory; --export needs a sweep")
        manifest, runs = results.read_results(path)
        return manifest, runs, []
    unfinished = options.include_unfinished
    manifest, runs, problems = collect(path, skip=out, include_unfinished=unfinished)
    if not runs:
        hint = "" if unfinished else " (--include-unfinished uses unfinished ones)"
        raise CommandError(
            f"no usable run in {path}: {len(problems)} runs are missing, "
            f"unfinished or corrupt{hint}"
        )
    for run in runs:  # kept runs come with the scores of their export
        run.scores = run.scores or run_scores(run.metrics, options.last)
    return manifest, runs, problems


def _run_key(run: Run) -> str:
    """What makes two stored runs the same run: the comparable config (the seed included, the
    operational fields left out), the steps and the task rule it was trained under."""
    try:
        config: Any = comparable(run.config, run.vqa_sha256)
    except (TypeError, ValueError):  # a row of an older version: compared as stored
        config = run.config
    return json.dumps([config, run.config.get("steps"), run.task_rule], sort_keys=True, default=str)


def _combine(paths: list[Path], loaded: list[Loaded]) -> Loaded:
    """Several studies as one: runs named ``STUDY/RUN``, grids and fields concatenated.

    A run that two studies hold (one borrowed it from the other, ``ane sweep --borrow``) is
    counted once, under the first study's name; the manifest lists it in ``shared_runs``."""
    names = [str(m.get("preset") or p.name) for p, (m, _, _) in zip(paths, loaded, strict=True)]
    if len(set(names)) != len(names):
        raise CommandError(f"the study {names[0]!r} is given twice")
    grids: list[Any] = []
    fields: list[str] = []
    runs: list[Run] = []
    problems: list[dict[str, str]] = []
    seen: dict[str, str] = {}
    shared: list[dict[str, str]] = []
    for name, (manifest, these, trouble) in zip(names, loaded, strict=True):
        grid = (manifest.get("study") or {}).get("grid") or {}
        grids += grid if isinstance(grid, list) else [grid]
        fields += [f for f in manifest.get("fields") or [] if f not in fields]
        for run in these:
            run.name = f"{name}/{run.name}"
            key = _run_key(run)
            if key in seen:
                shared.append({"run": run.name, "same_as": seen[key]})
                continue
            seen[key] = run.name
            runs.append(run)
        problems += [{**p, "run": f"{name}/{p['run']}"} for p in trouble]
    manifest = {"preset": " + ".join(names), "study": {"grid": grids}, "fields": fields}
    if shared:
        manifest["shared_runs"] = shared
    return manifest, runs, problems


def study_improvements(manifest: dict[str, Any]) -> Comparisons:
    """The comparisons a study's report gives by default: those its manifest or results
    record (``study.improvement``, several separated by ``;``), else its preset's (results
    exported before studies recorded one), else Ask & Explore over each other method."""
    text = (manifest.get("study") or {}).get("improvement")
    if text is None and manifest.get("preset") in PRESETS:
        text = PRESETS[str(manifest["preset"])].improvement
    return parse_improvements(text) if isinstance(text, str) else as_comparisons(IMPROVEMENT)


def study_blocks(manifest: dict[str, Any]) -> int | None:
    """The steps per block of the per-run success table a study's report gives by default: the
    ``blocks`` its manifest or results record, else its preset's (results exported before
    studies recorded one), else None (no table).

    Raises:
        CommandError: The study records blocks that are not a positive number of steps.
    """
    study = manifest.get("study") or {}
    if "blocks" in study:
        value = study["blocks"]
        if not is_blocks(value):
            raise CommandError(f"the study's blocks {value!r} is not a positive number of steps")
        return value
    preset = PRESETS.get(str(manifest.get("preset")))
    return preset.blocks if preset is not None else None


def _paths(
    sweep: str | Path | list[str | Path], out: str | Path | None, options: ReportOptions
) -> list[Path]:
    """The directories to report, checked with the options before anything is read.

    Raises:
        CommandError: No directory; several without ``out`` or with ``export``; an option
            that is not positive.
    """
    paths = [Path(p) for p in sweep] if isinstance(sweep, (list, tuple)) else [Path(sweep)]
    if not paths:
        raise CommandError("no directory to report")
    if len(paths) > 1 and (out is None or options.export is not None):
        raise CommandError("several directories make one report: give --out, and no --export")
    blocks = options.blocks
    if options.last <= 0 or options.resamples <= 0 or (blocks is not None and blocks <= 0):
        raise CommandError("--last, --resamples and --blocks must be positive")
    return paths


def _blocks(manifest: dict[str, Any], options: ReportOptions, paths: list[Path]) -> int | None:
    """The steps per block of the report's per-run table: the option's, else the study's.

    Raises:
        CommandError: The study records blocks that are not a positive number of steps.
    """
    if options.blocks is not None:
        return options.blocks
    try:
        return study_blocks(manifest)
    except CommandError as error:
        given = " + ".join(str(p) for p in paths)
        raise CommandError(f"{given}: {error}") from None


def report_grid(manifest: dict[str, Any]) -> dict[str, list[Any]]:
    """The grid of a manifest (or study) as one mapping, its fields in the manifest's order
    (``fields``: the grid's own, which JSON keys may have lost) and then the rest."""
    grid = merged_grid((manifest.get("study") or {}).get("grid") or {})
    order = [k for k in manifest.get("fields") or [] if k in grid]
    return {k: grid[k] for k in [*order, *(k for k in grid if k not in order)]}


def _figures(
    groups: list[Group],
    out: Path,
    title: str,
    reference: dict[tuple[str, str], float],
    options: ReportOptions,
) -> list[Path]:
    """The curves (one figure per metric of :data:`CURVES`) and the performance profiles."""
    files = [
        plot_curves(
            groups,
            m,
            out / f"curves_{m.replace('_mean', '')}.png",
            title=title,
            reference=reference,
            **options.bootstrap,
        )
        for m in CURVES
    ]
    files.append(
        plot_profiles(groups, out / "profiles_final_success.png", title=title, **options.bootstrap)
    )
    return files


def _export(loaded: Loaded, first: Path, options: ReportOptions, export: str | Path) -> list[Path]:
    """The sweep's results directory (``export``), with where it came from."""
    manifest, runs, problems = loaded
    return results.export_results(
        manifest,
        runs,
        Path(export),
        provenance={
            "sweep": portable_path(first, export),
            "last": options.last,
            "git_commit": provenance.git_commit(),
            "versions": provenance.versions(),
            "problems": problems,
        },
    )


def report_content(
    paths: list[Path],
    loaded: Loaded,
    groups: list[Group],
    reference: dict[tuple[str, str], float],
    blocks: int | None,
    options: ReportOptions,
) -> dict[str, Any]:
    """What a report says (``report.json`` less its ``files``): the groups' scores, the
    aggregate over tasks, the learned answers, the probability of improvement, the per-run
    blocks (with ``blocks``), the reference policies and the runs left out."""
    manifest, runs, problems = loaded
    opts = options.bootstrap
    compare = as_comparisons(options.improvement or study_improvements(manifest))
    wall = [float(r.metrics["wall_s"][-1]) for r in runs if len(r.metrics.get("wall_s", []))]
    result = {
        "sweep": " + ".join(shown_path(p) for p in paths),  # as the report shows it
        "preset": str(manifest.get("preset", paths[0].name)),
        "last": options.last,
        "resamples": options.resamples,
        "bootstrap_seed": options.seed,
        "groups": group_rows(groups, opts),
        "aggregate": aggregate_rows(groups, opts),
        "vqa": vqa_rows(groups, opts),
        "improvement": [row for c in compare for row in improvement_rows(groups, opts, c)],
        "problems": problems,
        "runs_used": len(runs),
        "reference": [
            {"setting": k[0], "policy": k[1], "success_rate": v} for k, v in reference.items()
        ],
        "wall_s": sum(wall) if wall else None,
    }
    held_out = held_out_groups(groups)
    if held_out is not None:  # pooled tables: the held-out seeds alone beside them
        result["held_out"] = {
            "groups": group_rows(held_out, opts),
            "improvement": [row for c in compare for row in improvement_rows(held_out, opts, c)],
        }
    if blocks is not None:
        result["blocks"] = block_table(groups, blocks)
    mechanism = mechanism_table(groups)
    if mechanism is not None:  # runs that log answer flips: solving against failing ones
        result["mechanism"] = mechanism
    if manifest.get("shared_runs"):  # several studies holding the same runs: counted once
        result["shared_runs"] = manifest["shared_runs"]
    return result


def _write_figures_and_tables(
    out: Path,
    groups: list[Group],
    reference: dict[tuple[str, str], float],
    result: dict[str, Any],
    options: ReportOptions,
) -> list[Path]:
    """The report's figures and CSV tables (``blocks.csv`` with blocks) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    files = _figures(groups, out, result["preset"], reference, options)
    files += write_tables(out, result["groups"], result["aggregate"], result["vqa"])
    if "blocks" in result:
        files.append(write_blocks(out, result["blocks"]))
    if "mechanism" in result:
        window = result["mechanism"]["window"]
        mechanism = out / "mechanism.png"
        files.append(plot_mechanism(groups, mechanism, title=result["preset"], window=window))
    return files


def make_report(
    sweep: str | Path | list[str | Path],
    out: str | Path | None = None,
    options: ReportOptions | None = None,
) -> dict[str, Any]:
    """Read a sweep directory (or a results directory, or several) and write its report.

    Args:
        sweep: The sweep directory (with ``sweep.json``), or a results directory (with
            ``runs.csv``: :mod:`curiosity.experiments.results`), read without its runs; or a
            list of such directories, reported together as one study (runs named
            ``STUDY/RUN``; needs ``out``, no ``export``), e.g. to compare an option measured
            in one study with the default measured in another.
        out: Where the report goes (default ``SWEEP/report``).
        options: How the runs are read, scored and tabulated (default :class:`ReportOptions`).

    Returns:
        The report's content (also in ``report.json``), with ``files`` and ``problems``.

    Raises:
        CommandError: Not a sweep or results directory, or no usable run in it.
    """
    options = options if options is not None else ReportOptions()
    paths = _paths(sweep, out, options)
    out = Path(out) if out is not None else paths[0] / "report"
    each = [_load(p, out, options) for p in paths]
    loaded = each[0] if len(each) == 1 else _combine(paths, each)
    blocks = _blocks(loaded[0], options, paths)  # checked before anything is written
    refs = read_reference(reference_path(paths[0], options.reference))
    groups = group_runs(loaded[1], report_grid(loaded[0]))
    result = report_content(paths, loaded, groups, refs, blocks, options)
    files = _write_figures_and_tables(out, groups, refs, result, options)
    md = summary_markdown(result, [f.name for f in files])
    with atomic_output(out / "summary.md") as tmp:
        tmp.write_text(md)
    files.append(out / "summary.md")
    if options.export is not None:
        files += _export(loaded, paths[0], options, options.export)
    result["files"] = [shown_path(f) for f in [*files, out / "report.json"]]
    result["markdown"] = md
    rundir.write_json(out / "report.json", {k: v for k, v in result.items() if k != "markdown"})
    return result
