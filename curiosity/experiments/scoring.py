"""Scoring for ``ane report``: per-run scores from the curves, runs grouped by configuration,
IQM with bootstrap intervals, the aggregate over settings, learned answers against the oracle
and the probability of improvement."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace
from typing import Any

import numpy as np

from curiosity.experiments import stats
from curiosity.experiments.naming import Comparison, as_comparison, format_value
from curiosity.experiments.records import IGNORED, LAST, Group, Run, completed, setting_of
from curiosity.experiments.results import downsample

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


VQA_SCORES = {
    "answer_accuracy": "answer accuracy",
    "flip_precision": "flip precision",
    "flip_recall": "flip recall",
}


VQA_REWARD = ("flips_per_step", "int_reward_raw_mean")


FLIPS_PER_QUESTION = "flips_per_question"
"""Answer flips per question asked and step (``flips_per_step`` over ``n``), scored as the run's
mean."""


GEOMETRY = ("x_span", "pair_distance", "ordered_pairs")
"""The spheres' geometry (:mod:`curiosity.env.geometry`), scored over a run's last rollouts as
``final_NAME``."""


def ffill(values: np.ndarray) -> np.ndarray:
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
    filled = np.nan_to_num(ffill(success), nan=0.0)
    steps = np.diff(np.concatenate([[0.0], t]))
    hits = np.flatnonzero(success > 0)
    return {
        "final_success": _nanmean(success[-last:]),
        "auc_success": float((filled * steps).sum() / t[-1]),
        "steps_to_success": float(t[hits[0]]) if hits.size else float(t[-1]),
        "succeeded": 1.0 if hits.size else 0.0,
        "final_return": _nanmean(metrics["ext_return_mean"][-last:]),
        **{
            k: _nanmean(metrics[k])
            for k in (*VQA_SCORES, *VQA_REWARD, FLIPS_PER_QUESTION)
            if k in metrics
        },
        **{f"final_{k}": _nanmean(metrics[k][-last:]) for k in GEOMETRY if k in metrics},
    }


def block_success(metrics: dict[str, np.ndarray], steps: int) -> list[float]:
    """A run's success rate in each block of ``steps`` environment steps (``ane report
    --blocks``): the mean of its down-sampled curve (:func:`~curiosity.experiments.results.
    downsample`, the points of ``curves.csv``) over the points that end in the block, NaN where
    none has a value. Taken from the curve, not the full metrics, so a sweep and its results
    directory give the same numbers. The blocks are the run's steps divided by ``steps``,
    rounded (at least one); the steps past the last whole block (the last rollout overshoots a
    round budget: 1,000,448 steps for 10⁶) count in it.

    Raises:
        ValueError: ``steps`` is not positive.
    """
    if steps <= 0:
        raise ValueError(f"blocks must be a positive number of steps, got {steps}")
    curve = downsample(metrics)
    t, success = curve["timesteps"], curve["success_rate"]
    if not len(t):
        return []
    count = max(1, round(float(t[-1]) / steps))
    index = np.minimum(np.ceil(t / steps).astype(int) - 1, count - 1)
    return [_nanmean(success[index == b]) for b in range(count)]


def block_table(groups: list[Group], steps: int) -> dict[str, Any]:
    """Each run's success rate per block of ``steps`` steps (:func:`block_success`), run by run
    in the groups' order: the report's ``blocks``."""
    return {
        "steps": steps,
        "runs": [
            {
                "configuration": g.label,
                "seed": r.config.get("seed"),
                "run": r.name,
                "success_rate": block_success(r.metrics, steps),
            }
            for g in groups
            for r in g.runs
        ],
    }


def summarize(
    values: list[float], *, resamples: int, seed: int, strata: list[list[float]] | None = None
) -> dict[str, Any]:
    """IQM (rliable's, :func:`~curiosity.experiments.stats.iqm`), its stratified-bootstrap 95%
    interval, the fractional-weight IQM, the mean and the values (NaNs dropped)."""
    strata = strata if strata is not None else [values]
    clean = [[v for v in s if not math.isnan(v)] for s in strata]
    flat = [v for s in clean for v in s]
    if not flat:
        return {
            "iqm": math.nan,
            "ci": [math.nan, math.nan],
            "iqm_fractional": math.nan,
            "mean": math.nan,
            "n": 0,
            "values": values,
        }
    low, high = stats.stratified_bootstrap_ci(clean, stats.iqm, resamples=resamples, seed=seed)
    return {
        "iqm": stats.iqm(flat),
        "ci": [low, high],
        "iqm_fractional": stats.iqm_fractional(flat),
        "mean": float(np.mean(flat)),
        "n": len(flat),
        "values": values,
    }


def _key(config: dict[str, Any]) -> str:
    return json.dumps(
        {k: v for k, v in config.items() if k not in IGNORED}, sort_keys=True, default=str
    )


def group_runs(runs: list[Run], grid: dict[str, list[Any]] | None = None) -> list[Group]:
    """Runs grouped by configuration, labelled by the fields that differ between groups (in the
    order of the sweep's ``grid``, then by name) and sorted by the grid's order of values."""
    grid = grid or {}
    grid_order = list(grid)
    groups: dict[str, Group] = {}
    for run in runs:
        config = completed(run.config)  # an older run's config reads as a newer one's
        key = _key(config)
        groups.setdefault(
            key, Group(key, {k: v for k, v in config.items() if k not in IGNORED}, [])
        )
        groups[key].runs.append(run)
    found = list(groups.values())
    fields_all = sorted({k for g in found for k in g.config})
    varying = [
        k for k in fields_all if len({json.dumps(g.config.get(k), default=str) for g in found}) > 1
    ]
    # the grid's fields name a group; other differing fields only where those do not tell two
    # groups apart (not, e.g., the goal that the task implies)
    ordered = [k for k in grid_order if k in varying]
    for k in (k for k in varying if k not in grid_order):
        if _distinct(found, ordered):
            break
        ordered.append(k)
    for g in found:
        g.params = {k: g.config.get(k) for k in ordered}
        g.runs.sort(key=lambda r: int(r.config.get("seed", 0)))
    _label(found)
    first_seen = {
        k: list(
            dict.fromkeys(
                [json.dumps(v, default=str) for v in grid.get(k, [])]
                + [json.dumps(g.params[k], default=str) for g in found]
            )
        )
        for k in ordered
    }

    def sort_key(g: Group) -> list[int]:  # the values' order in the sweep's plan
        return [first_seen[k].index(json.dumps(g.params[k], default=str)) for k in ordered]

    return sorted(found, key=sort_key)


def held_out_groups(groups: list[Group]) -> list[Group] | None:
    """The groups with only their held-out runs (seeds from
    :data:`~curiosity.experiments.stats.HELD_OUT_FROM`), where some group holds both held-out
    and selection seeds (a confirmation pooled with the seeds that chose the defaults); groups
    without a held-out run are left out. None where no group mixes the two: the report's own
    tables already hold one seed set.
    """

    def held_out(run: Run) -> bool:
        return int(run.config.get("seed", 0)) >= stats.HELD_OUT_FROM

    mixed = any(len({held_out(r) for r in g.runs}) == 2 for g in groups)
    if not mixed:
        return None
    kept = [replace(g, runs=[r for r in g.runs if held_out(r)]) for g in groups]
    return [g for g in kept if g.runs]


def group_rows(groups: list[Group], opts: dict[str, Any]) -> list[dict[str, Any]]:
    """Each group's row of the report: its configuration, seeds and runs, how many succeeded,
    and the summary (:func:`summarize`, ``opts``: its keyword arguments) of each of
    :data:`SCORES`."""
    rows = []
    for g in groups:
        seeds = [r.config.get("seed") for r in g.runs]
        rows.append(
            {
                "label": g.label,
                "params": g.params,
                "config": g.config,
                "seeds": seeds,
                "seed_set": stats.seed_set(seeds),
                "runs": [r.name for r in g.runs],
                "succeeded": int(sum(r.scores["succeeded"] for r in g.runs)),
                "scores": {s: summarize([r.scores[s] for r in g.runs], **opts) for s in SCORES},
            }
        )
    return rows


def _label(groups: list[Group]) -> None:
    """Each group's label: its parameters, less those its runs' sweep names leave out.

    A sweep names a run by the fields of its own grid (``task=goal,method=ppo/seed=0``), so
    a field another grid of the study varies (the ordering task's ``rung``) is left out of
    the dense goal's label, as of its directory name. Where that would give two groups one
    label (a report over several sweeps that differ in a field neither names), every label
    keeps all the parameters.
    """
    full = [
        ",".join(f"{k}={format_value(v)}" for k, v in g.params.items()) or "all" for g in groups
    ]
    short = []
    for g in groups:
        named = _named_fields(g.runs[0].name) if g.runs else None
        shown = {k: v for k, v in g.params.items() if named is None or k in named}
        short.append(",".join(f"{k}={format_value(v)}" for k, v in shown.items()) or "all")
    labels = short if len(set(short)) == len(groups) else full
    for g, label in zip(groups, labels, strict=True):
        g.label = label


def _named_fields(name: str) -> set[str] | None:
    """The fields a sweep's run name spells (``task=goal,method=ppo/seed=0``: task, method);
    None for a name that spells none (a run directory outside a sweep)."""
    config_part = name.rsplit("/", 1)[0] if "/" in name else name
    named = {part.partition("=")[0] for part in config_part.split(",") if "=" in part}
    return named or None


def _distinct(groups: list[Group], keys: list[str]) -> bool:
    labels = {json.dumps([g.config.get(k) for k in keys], default=str) for g in groups}
    return bool(keys) and len(labels) == len(groups)


def label_without(params: dict[str, Any], *keys: str) -> str:
    """The grid values of a group but ``keys``, as ``field=value,...`` (``all``: none left).

    >>> label_without({"task": "goal", "method": "ane", "hops": 1}, "task")
    'method=ane,hops=1'
    """
    rest = {k: v for k, v in params.items() if k not in keys}
    return ",".join(f"{k}={format_value(v)}" for k, v in rest.items()) or "all"


Matched = dict[str, dict[tuple[str, ...], dict[str, Group]]]
"""Groups matched for a comparison: their other fields (``rest``) -> their values of the
compared fields -> setting -> group."""


def matched_groups(groups: list[Group], keys: list[str]) -> Matched:
    """The groups by their other fields (task and rung left out), their values of ``keys``
    and their setting: who is compared with whom."""
    by_rest: Matched = {}
    for g in groups:
        rest = label_without(g.params, *keys, "task", "rung")
        mine = tuple(format_value(g.params[k]) for k in keys)
        by_rest.setdefault(rest, {}).setdefault(mine, {})[setting_of(g.config)] = g
    return by_rest


def improvement_scores(
    ours: dict[str, Group], theirs: dict[str, Group], scope: list[str], opts: dict[str, Any]
) -> tuple[str, dict[str, Any]]:
    """Which seeds the comparison holds (:func:`~curiosity.experiments.stats.seed_set`) and the
    probability of improvement (with its bootstrap interval, ``opts``: resamples and seed) of
    ``ours`` over ``theirs`` on the settings of ``scope`` (strata), for each score of
    :data:`AGGREGATED`."""
    seeds = [r.config.get("seed") for s in scope for g in (ours[s], theirs[s]) for r in g.runs]
    scores = {}
    for score in AGGREGATED:
        pairs = [
            ([r.scores[score] for r in ours[s].runs], [r.scores[score] for r in theirs[s].runs])
            for s in scope
        ]
        est, low, high = stats.probability_of_improvement_ci(pairs, **opts)
        scores[score] = {"p": est, "ci": [low, high]}
    return stats.seed_set(seeds), scores


def improvement_rows(
    groups: list[Group], opts: dict[str, Any], compare: tuple[str, str] | Comparison = IMPROVEMENT
) -> list[dict[str, Any]]:
    """Probability of improvement of the groups with the compared values (``field == value``,
    or several fields at once) over each other combination of those fields' values, matched on
    every other field, per setting and over all settings (strata), on the final success and the
    success AUC.

    A row's ``field``, ``value`` and ``baseline`` are the field, its value and the other value
    for a one-field comparison, and ``k,k`` / ``k=v,k=v`` texts for several fields."""
    pairs_ = as_comparison(compare)
    keys = [k for k, _ in pairs_]
    value = tuple(v for _, v in pairs_)
    if not groups or any(k not in groups[0].params for k in keys):
        return []

    def label(values: tuple[str, ...]) -> str:
        if len(keys) == 1:
            return values[0]
        return ",".join(f"{k}={v}" for k, v in zip(keys, values, strict=True))

    rows = []
    for rest, values in matched_groups(groups, keys).items():
        ours = values.get(value)
        if ours is None:
            continue
        for other, theirs in values.items():
            common = [s for s in ours if s in theirs] if other != value else []
            for scope in [*([[c] for c in common]), common if len(common) > 1 else []]:
                if not scope:
                    continue
                seed_set, scores = improvement_scores(ours, theirs, scope, opts)
                row = {
                    "setting": scope[0] if len(scope) == 1 else "all",
                    "rest": rest,
                    "field": ",".join(keys),
                    "value": label(value),
                    "baseline": label(other),
                    "scores": scores,
                    "seed_set": seed_set,
                }
                rows.append(row)
    return rows


def aggregate_rows(groups: list[Group], opts: dict[str, Any]) -> list[dict[str, Any]]:
    """Success scores across tasks: strata = tasks, for every setting of the other fields
    (``opts``: the keyword arguments of :func:`summarize`)."""
    if not groups or "task" not in groups[0].params:
        return []
    settings: dict[str, dict[str, list[Group]]] = {}
    for g in groups:
        settings.setdefault(label_without(g.params, "task", "rung"), {})[setting_of(g.config)] = [g]
    rows = []
    for label, by_task in settings.items():
        if len(by_task) < 2:
            continue
        strata = {
            s: [[r.scores[s] for r in gs[0].runs] for gs in by_task.values()] for s in AGGREGATED
        }
        seeds = [r.config.get("seed") for gs in by_task.values() for r in gs[0].runs]
        rows.append(
            {
                "label": label,
                "tasks": list(by_task),
                "seed_set": stats.seed_set(seeds),
                "runs": sum(len(gs[0].runs) for gs in by_task.values()),
                "scores": {
                    s: summarize([v for st in strata[s] for v in st], strata=strata[s], **opts)
                    for s in AGGREGATED
                },
            }
        )
    return rows


def vqa_rows(groups: list[Group], opts: dict[str, Any]) -> list[dict[str, Any]]:
    """Groups whose answers are not the exact ground truth (learned answers, or ground truth with
    answer noise): answer quality against the truth, and their intrinsic reward against the same
    configuration with exact oracle answers."""
    rows = []
    for g in groups:
        noisy = g.config.get("answer_noise", "none") != "none"
        if g.config.get("answers", "oracle") == "oracle" and not noisy:
            continue
        twin_config = {**g.config, "answers": "oracle", "vqa_checkpoint": None}
        if noisy:
            twin_config.update(answer_noise="none", noise_rate=0.0)
        twin = next((o for o in groups if o.config == twin_config), None)
        seeds = [r.config.get("seed") for r in g.runs]
        row: dict[str, Any] = {
            "label": g.label,
            "seeds": seeds,
            "seed_set": stats.seed_set(seeds),
            "oracle": twin.label if twin else None,
            "scores": {
                s: summarize([r.scores.get(s, math.nan) for r in g.runs], **opts)
                for s in VQA_SCORES
            },
        }
        for key in VQA_REWARD:
            learned = _nanmean(np.array([r.scores.get(key, math.nan) for r in g.runs]))
            oracle = (
                _nanmean(np.array([r.scores.get(key, math.nan) for r in twin.runs]))
                if twin
                else math.nan
            )
            ratio = learned / oracle if oracle and not math.isnan(oracle) else math.nan
            row[key] = {"learned": learned, "oracle": oracle, "ratio": ratio}
        rows.append(row)
    return rows
