"""A study's results as files a clone keeps: a per-run table and down-sampled curves.

A results directory (``docs/results/STUDY/``) holds:

* ``runs.csv``: one row per finished run: its run name, the fields a study varies (task, rung,
  method, answers, hops, questions per step, intrinsic only, GAE mode, minibatch), the seed and
  steps, the scores of ``ane report`` computed from the run's full metrics (final success, success
  AUC, steps to the first success, ...), its wall time and commit, and its whole config (JSON);
* ``curves.csv``: each run's success rate and extrinsic return against timesteps, averaged
  over bins of consecutive rollouts (at most :data:`CURVE_POINTS` points per run), and beside
  them the mechanism metrics :data:`MECHANISM_CURVES` (empty in the files of runs made before
  runs logged them);
* ``study.json``: the study (preset, grid, seeds, steps) and where the files came from.

Paths are recorded relative to the results directory, or by name
(:mod:`curiosity.experiments.paths`): nothing of the machine that wrote them.

``ane report SWEEP --export DIR`` writes them from a sweep directory; ``ane report DIR`` reads
them back and writes every table and figure of the report without the run directories.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.errors import CommandError
from curiosity.experiments import checks
from curiosity.experiments.paths import portable_config
from curiosity.experiments.records import Run
from curiosity.io import atomic_output

RUNS = "runs.csv"
CURVES = "curves.csv"
STUDY = "study.json"
CURVE_POINTS = 100
"""Points per run in ``curves.csv``."""
CURVE_METRICS: tuple[str, ...] = ("success_rate", "ext_return_mean")
"""The curves every ``curves.csv`` has."""
MECHANISM_CURVES: tuple[str, ...] = (
    "flips_per_question",
    "int_reward_mean",
    "x_span",
    "pair_distance",
    "ordered_pairs",
)
"""The curves of what a run did besides succeeding (flips per question and step, the normalised
intrinsic reward, the spheres' geometry: :mod:`curiosity.env.geometry`); optional when read."""
ALL_CURVES: tuple[str, ...] = (*CURVE_METRICS, *MECHANISM_CURVES)
KEY_FIELDS: tuple[str, ...] = (
    "task",
    "rung",
    "method",
    "answers",
    "hops",
    "questions_per_step",
    "intrinsic_only",
    "gae",
    "batch_size",
    "obs",
    "answer_noise",
    "noise_rate",
    "noise_band",
)
SCORE_FIELDS: tuple[str, ...] = (
    "final_success",
    "auc_success",
    "steps_to_success",
    "succeeded",
    "final_return",
    "answer_accuracy",
    "flip_precision",
    "flip_recall",
    "flips_per_step",
    "int_reward_raw_mean",
    "flips_per_question",
    "final_x_span",
    "final_pair_distance",
    "final_ordered_pairs",
)


def is_results_dir(path: Path) -> bool:
    """Whether ``path`` is a results directory (it holds ``runs.csv``)."""
    return (path / RUNS).is_file()


def downsample(
    metrics: dict[str, np.ndarray],
    points: int = CURVE_POINTS,
) -> dict[str, np.ndarray]:
    """The curves averaged over at most ``points`` bins of consecutive rollouts (each bin ends at
    its last rollout's timesteps; NaN rollouts, where no episode ended, are skipped)."""
    t = np.asarray(metrics["timesteps"], dtype=float)
    edges = np.linspace(0, len(t), min(points, len(t)) + 1).round().astype(int)
    out: dict[str, np.ndarray] = {"timesteps": t[edges[1:] - 1]}
    for key in ALL_CURVES:
        values = np.asarray(metrics.get(key, np.full(len(t), np.nan)), dtype=float)
        binned = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            part = values[lo:hi]
            part = part[~np.isnan(part)]
            binned.append(float(part.mean()) if part.size else math.nan)
        out[key] = np.array(binned)
    return out


def _number(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return value


RUNS_HEADER: tuple[str, ...] = (
    "run",
    *KEY_FIELDS,
    "seed",
    "steps",
    *SCORE_FIELDS,
    "wall_s",
    "commit",
    "task_rule",
    "vqa_sha256",
    "config",
)
"""The columns of ``runs.csv``."""


def run_row(run: Run, dest: Path) -> list[Any]:
    """A scored run's row of ``runs.csv`` in the results directory ``dest`` (its config's
    paths recorded relative to ``dest``: :func:`~curiosity.experiments.paths.portable_config`),
    in the order of :data:`RUNS_HEADER`."""
    c = run.config
    stored = json.dumps(portable_config(c, dest), sort_keys=True)
    wall = run.metrics.get("wall_s")
    return [
        run.name,
        *(_cell(c.get(k)) for k in KEY_FIELDS),
        c.get("seed"),
        c.get("steps"),
        *(_number(float(run.scores.get(s, math.nan))) for s in SCORE_FIELDS),
        _number(float(wall[-1])) if wall is not None else "",
        run.commit or "",
        json.dumps(run.task_rule, sort_keys=True) if run.task_rule else "",
        run.vqa_sha256 or "",
        stored,
    ]


def curve_rows(run: Run) -> list[list[Any]]:
    """A run's rows of ``curves.csv``: its :func:`downsample`'d curves, point by point."""
    d = downsample(run.metrics)
    return [
        [run.name, int(t), *(_number(float(d[k][i])) for k in ALL_CURVES)]
        for i, t in enumerate(d["timesteps"])
    ]


def study_record(
    manifest: dict[str, Any], runs: list[Run], provenance: dict[str, Any]
) -> dict[str, Any]:
    """``study.json`` of a sweep's export: its study, fields, seeds, steps and provenance."""
    return {
        "kind": "ane-results",
        "version": 1,
        "preset": manifest.get("preset"),
        "study": manifest.get("study"),
        "fields": manifest.get("fields"),
        "seeds": manifest.get("seeds"),
        "steps": manifest.get("steps"),
        "runs": len(runs),
        "provenance": provenance,
    }


def _write_csv(path: Path, header: list[str], rows: Iterable[list[Any]]) -> None:
    with atomic_output(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


def export_results(
    manifest: dict[str, Any], runs: list[Run], dest: Path, *, provenance: dict[str, Any]
) -> list[Path]:
    """Write ``runs.csv``, ``curves.csv`` and ``study.json`` of scored runs into ``dest``.

    Args:
        manifest: The sweep's manifest.
        runs: The runs, with their ``scores`` filled in.
        dest: The results directory (created).
        provenance: Where the export came from (sweep directory, versions, commit).

    Returns:
        The files written.
    """
    dest.mkdir(parents=True, exist_ok=True)
    _write_csv(dest / RUNS, list(RUNS_HEADER), (run_row(run, dest) for run in runs))
    curves = (row for run in runs for row in curve_rows(run))
    _write_csv(dest / CURVES, ["run", "timesteps", *ALL_CURVES], curves)
    study = study_record(manifest, runs, provenance)
    with atomic_output(dest / STUDY) as tmp:
        tmp.write_text(json.dumps(study, indent=2) + "\n")  # unsorted: grid order is meaningful
    return [dest / RUNS, dest / CURVES, dest / STUDY]


def _cell(value: Any) -> Any:
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    return value


def _read_study(path: Path) -> dict[str, Any]:
    """``study.json`` of a results directory, checked.

    Raises:
        CommandError: Missing, unreadable or not a study's record.
    """
    try:
        study = json.loads((path / STUDY).read_text())
    except FileNotFoundError:
        raise CommandError(f"{path}: missing {STUDY} (ane report --export writes one)") from None
    except (OSError, ValueError, UnicodeDecodeError) as error:
        raise CommandError(f"{path / STUDY} is not readable: {error}") from None
    checks.check_study(path / STUDY, study)
    return study


def run_of_row(row: dict[str, str], config: dict[str, Any]) -> Run:
    """The run of a row of ``runs.csv`` (its config already parsed and checked): its stored
    scores, and of its metrics only its wall time (``wall_s``; the curves come from
    ``curves.csv``).

    Raises:
        ValueError: Its ``task_rule`` is not a JSON object.
    """
    scores = {s: float(row[s]) if row.get(s) not in (None, "") else math.nan for s in SCORE_FIELDS}
    metrics = {"wall_s": np.asarray([float(row["wall_s"])])} if row.get("wall_s") else {}
    rule = json.loads(row["task_rule"]) if row.get("task_rule") else None
    if rule is not None and not isinstance(rule, dict):
        raise ValueError(f"task_rule of {row['run']} is not an object")
    return Run(
        row["run"],
        config,
        "finished",
        metrics,
        scores,
        commit=row.get("commit") or None,
        task_rule=rule,
        vqa_sha256=row.get("vqa_sha256") or None,
    )


def _read_runs(path: Path) -> dict[str, Run]:
    """The runs of ``runs.csv`` by name (KeyError, ValueError... on a corrupt file)."""
    runs: dict[str, Run] = {}
    with (path / RUNS).open(newline="") as f:
        reader = csv.DictReader(f)
        checks.check_runs_header(path / RUNS, reader.fieldnames)
        for row in reader:
            config = json.loads(row["config"])
            checks.check_run_row(path / RUNS, row, config)
            runs[row["run"]] = run_of_row(row, config)
    return runs


def _read_curves(path: Path, names: Iterable[str]) -> dict[str, dict[str, list[float]]]:
    """Each run's points of ``curves.csv`` (KeyError for a run ``names`` lacks)."""
    curves: dict[str, dict[str, list[float]]] = {
        name: {k: [] for k in ("timesteps", *ALL_CURVES)} for name in names
    }
    with (path / CURVES).open(newline="") as f:
        for row in csv.DictReader(f):
            curve = curves[row["run"]]
            curve["timesteps"].append(float(row["timesteps"]))
            for k in ALL_CURVES:
                value = row[k] if k in CURVE_METRICS else row.get(k, "")
                curve[k].append(float(value) if value not in ("", None) else math.nan)
    return curves


def read_results(path: Path) -> tuple[dict[str, Any], list[Run]]:
    """The study and the runs (with stored scores and down-sampled metrics) of a results
    directory.

    Raises:
        CommandError: A missing, corrupt or inconsistent file (one line saying which).
    """
    study = _read_study(path)
    try:
        runs = _read_runs(path)
        curves = _read_curves(path, runs)
    except FileNotFoundError as error:
        raise CommandError(f"{path}: missing {Path(str(error.filename)).name}") from None
    except (KeyError, ValueError, TypeError, csv.Error, UnicodeDecodeError) as error:
        raise CommandError(
            f"{path}: a corrupt results file ({type(error).__name__}: {error})"
        ) from None
    for run in runs.values():
        curve = curves[run.name]
        checks.check_curve(path / CURVES, run.name, curve["success_rate"], "success_rate")
        run.metrics = {**{k: np.asarray(v, dtype=float) for k, v in curve.items()}, **run.metrics}
        if not run.metrics["timesteps"].size:
            raise CommandError(f"{path / CURVES} has no curve of run {run.name}")
    if not runs:
        raise CommandError(f"{path / RUNS} holds no run")
    return study, list(runs.values())
