"""The paper's studies (figures 3-6 and appendix C) as sweep presets, and custom JSON grids.

A study is a base ``TrainConfig`` dict (on top of the config's defaults) and a grid: every
combination of the grid's values is one configuration, trained once per seed. Grid fields keep
their order: it is the order of the fields in the run names (``task=goal,method=ane``). A grid
may also be a list of such grids, whose configurations are united: for example the dense task
once and the ordering task on every rung of its ladder.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from curiosity.errors import CommandError
from curiosity.experiments.naming import parse_improvements

TASKS = ["goal", "ordering"]
"""The dense (object alignment) and the sparse (object ordering) task of the paper."""

SWEEP_BASE: dict[str, Any] = {"threads": 1, "vec_env": "batched", "workers": 0}
"""What every sweep run uses unless its study says otherwise: one torch thread per run (runs
are the unit of parallelism) and the batched envs stepped in the run's own process."""


@dataclass(frozen=True)
class Study:
    """A sweep: base config + grid.

    Attributes:
        name: Preset name, or ``grid:FILE`` for a custom grid.
        description: What the study shows.
        base: TrainConfig fields common to all runs (over ``SWEEP_BASE`` and the defaults).
        grid: Field -> values; the configurations are the grid's cartesian product. Or a list
            of such grids: the union of their products.
        needs_vqa: Whether the study needs a VQA checkpoint (``--vqa``).
        improvement: ``FIELD=VALUE`` whose probability of improvement over the field's other
            values its report gives by default (``ane report --improvement``): the
            comparison the study is about. ``FIELD=VALUE,FIELD=VALUE`` compares that
            combination with every other one of those fields; several comparisons are
            separated by ``;``, each with its own table.
        blocks: Steps per block of the per-run success table its report gives by default
            (``ane report --blocks``), or None for none.
    """

    name: str
    description: str
    base: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] | list[dict[str, list[Any]]] = field(default_factory=dict)
    needs_vqa: bool = False
    improvement: str = "method=ane"
    blocks: int | None = None

    @property
    def grids(self) -> list[dict[str, list[Any]]]:
        """The grid as a list of grids (one for a plain grid)."""
        return list(self.grid) if isinstance(self.grid, list) else [self.grid]

    @property
    def fields(self) -> list[str]:
        """Every field some grid varies, in order of first appearance."""
        return list(dict.fromkeys(k for g in self.grids for k in g))

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "base": self.base,
            "grid": self.grid,
            "needs_vqa": self.needs_vqa,
            "improvement": self.improvement,
            "blocks": self.blocks,
        }


METHODS = ["ppo", "icm", "rnd", "ane"]
LADDER = ["r10", "r3", "r1", "full"]
"""The ordering task's sparsity ladder, easiest first (:data:`curiosity.env.tasks.LADDER`)."""
SEPARATING_RUNG = "r1"
"""The sparse rung of the studies beside sparsity and of ``sparsity-long`` (random-policy success
about 1% per episode): at 3 x 10^5 steps every method solves r3 and r10, and r1 is the hardest
rung some method solves and the one on which they differ (docs/results.md, the sparsity study).
It was r3 while the studies ran at 10^5 steps, where r3 separated the methods."""
DEFAULTS_RUNG = "r3"
"""The sparse rung of the ``defaults`` study (10^5 steps), committed with it, and of the
``pixels`` spot check, which runs at the same budget so that it compares with those state runs."""
STUDY_BASE: dict[str, Any] = {"obs": "state", "steps": 300_000, "batch_size": 16}
"""What the paper's studies share (over :data:`SWEEP_BASE`): state observations, 3 x 10^5 steps
(``--obs pixels`` and ``--steps`` override them) and the authors' PPO minibatch of 16 (8x the
Adam steps per sample of ``ane train``'s default 8 minibatches per rollout; on the r3 rung it
raised both PPO's and Ask & Explore's success, docs/results.md#defaults-decided-by-evidence)."""


CONFIRM_BASE: dict[str, Any] = {
    **STUDY_BASE,
    "steps": 1_000_000,
    "task": "ordering",
    "rung": "full",
}
"""The confirmation study's setting (docs/results/confirm/PLAN.md): the full ordering rule at
10^6 steps, as ``sparsity-long``'s full-rule runs, whose seeds 0-4 it borrows."""
HELD_OUT_SEEDS = 5
"""Seeds from this one up are held out for confirmation: no setting was chosen on them."""
NOISE_BAND = 0.02
"""The ``band`` answer noise of the ``noise`` study (metres): the margin below which 93% of the
default VQA model's one-hop errors lie (docs/results/confirm/PLAN.md says how it was set)."""


def _dense_and(rungs: list[str], **grid: list[Any]) -> list[dict[str, list[Any]]]:
    """The dense task, then the ordering task on ``rungs``, each crossed with ``grid``."""
    return [{"task": ["goal"], **grid}, {"task": ["ordering"], "rung": rungs, **grid}]


_SETTINGS = [SEPARATING_RUNG]
PRESETS: dict[str, Study] = {
    s.name: s
    for s in (
        Study(
            "defaults",
            "the paper-study defaults decided by evidence: GAE mode for every "
            "method on the dense task and the r3 rung (state observations, 10^5 steps)",
            {"obs": "state"},
            _dense_and([DEFAULTS_RUNG], method=METHODS, gae=["episodic", "non-episodic"]),
            improvement="gae=non-episodic",
        ),
        Study(
            "sparsity",
            "figure 3: PPO, ICM, RND and Ask & Explore on the dense task and on "
            "every rung of the ordering ladder",
            dict(STUDY_BASE),
            _dense_and(LADDER, method=METHODS),
            blocks=100_000,
        ),
        Study(
            "sparsity-long",
            "figure 3 at 10^6 steps: the four methods on the full ordering "
            "rule and on the separating rung",
            {**STUDY_BASE, "steps": 1_000_000},
            {"task": ["ordering"], "rung": ["full", SEPARATING_RUNG], "method": METHODS},
            blocks=100_000,
        ),
        Study(
            "complexity",
            "figure 4: Ask & Explore with one-, two- and three-hop questions",
            {**STUDY_BASE, "method": "ane"},
            _dense_and(_SETTINGS, hops=[1, 2, 3]),
            improvement="hops=1",
        ),
        Study(
            "density",
            "figure 5 (appendix C.1): Ask & Explore with n questions per step, with "
            "the faithful pool and with two deviations: S de-duplicated by answer function, "
            "and a retirement rate that can trigger (flips per time asked >= 0.05)",
            {**STUDY_BASE, "method": "ane"},
            [
                *_dense_and(_SETTINGS, questions_per_step=[1, 2, 4, 8]),
                *_dense_and(_SETTINGS, questions_per_step=[1, 4], pool_dedup=["answers"]),
                *_dense_and(
                    _SETTINGS, questions_per_step=[1, 4], retire_rate=["asked"], alpha=[0.05]
                ),
            ],
            improvement="questions_per_step=1",
        ),
        Study(
            "vqa",
            "figure 6 (appendix C.2): Ask & Explore with ground-truth vs learned (VQA) answers",
            {**STUDY_BASE, "method": "ane"},
            _dense_and(_SETTINGS, answers=["oracle", "vqa", "vqa-positions"]),
            needs_vqa=True,
            improvement="answers=oracle",
        ),
        Study(
            "exploration",
            "appendix C.3: pure exploration (intrinsic reward only) with ICM, "
            "RND and Ask & Explore",
            {**STUDY_BASE, "intrinsic_only": True},
            _dense_and(_SETTINGS, method=["icm", "rnd", "ane"]),
        ),
        Study(
            "confirm",
            "the pre-registered confirmation of the sparse claim "
            "(docs/results/confirm/PLAN.md): PPO, ICM, RND, Ask & Explore and Ask & Explore "
            "with 8 questions per step on the full ordering rule at 10^6 steps; held-out "
            "seeds 5-14, n = 8 also on 0-4; the others' seeds 0-4 borrowed from "
            "sparsity-long",
            dict(CONFIRM_BASE),
            [{"method": METHODS}, {"method": ["ane"], "questions_per_step": [8]}],
            # H1-H3 (n = 1 over each baseline), then H4 and H5 (n = 8 over every other arm)
            improvement="method=ane; method=ane,questions_per_step=8",
            blocks=100_000,
        ),
        Study(
            "confirm-vqa",
            "the confirmation's conditional arm (docs/results/confirm/"
            "PLAN.md): Ask & Explore, 8 questions per step, learned (VQA) answers, on the full "
            "ordering rule at 10^6 steps, held-out seeds 5-9",
            {**CONFIRM_BASE, "method": "ane", "questions_per_step": 8},
            {"answers": ["vqa"]},
            needs_vqa=True,
            improvement="answers=vqa",
            blocks=100_000,
        ),
        Study(
            "noise",
            "what answer errors do to the bonus (docs/results/confirm/PLAN.md): Ask "
            "& Explore on r1 at 3 x 10^5 steps with ground-truth answers made wrong "
            "symmetrically (p = 0.01, 0.03, 0.1) or as coin flips within 0.02 m of a "
            "relation's edge, against exact answers; seeds 0-9",
            {**STUDY_BASE, "method": "ane", "task": "ordering", "rung": SEPARATING_RUNG},
            [
                {"answer_noise": ["none"]},
                {"answer_noise": ["symmetric"], "noise_rate": [0.01, 0.03, 0.1]},
                {"answer_noise": ["band"], "noise_band": [NOISE_BAND]},
            ],
            improvement="answer_noise=none,noise_rate=0.0",  # every noise arm against exact
            blocks=100_000,
        ),
        Study(
            "pixels",
            "spot check of the headline comparison from pixels: the four methods on "
            "the r3 rung, 64x64 frames, 10^5 steps, the rung and budget of the defaults "
            "study's state runs (a pixel run costs about 5x a state run)",
            {**STUDY_BASE, "obs": "pixels", "steps": 100_000},
            {"task": ["ordering"], "rung": [DEFAULTS_RUNG], "method": METHODS},
        ),
    )
}


def merged_grid(grid: dict[str, list[Any]] | list[dict[str, list[Any]]]) -> dict[str, list[Any]]:
    """One field -> values mapping of a grid or list of grids (fields and values in order of first
    appearance): the order in which a report lists the configurations."""
    order: list[str] = []
    values: dict[str, list[Any]] = {}
    for g in grid if isinstance(grid, list) else [grid]:
        previous = None
        for key, these in g.items():
            if key not in values:  # right after the field it follows in its own grid
                order.insert(order.index(previous) + 1 if previous is not None else 0, key)
                values[key] = []
            values[key] += [v for v in these if v not in values[key]]
            previous = key
    return {k: values[k] for k in order}


def is_blocks(value: object) -> bool:
    """Whether ``value`` can be a study's ``blocks``: None (no table) or a positive int of steps
    (a JSON ``true`` is not one)."""
    return value is None or (isinstance(value, int) and not isinstance(value, bool) and value > 0)


_GRID_KEYS = {"base", "grid", "description", "name", "improvement", "blocks"}


def _config_fields() -> set[str]:
    from curiosity.training.config import TrainConfig

    return {f.name for f in fields(TrainConfig)}


def _read_grid_file(path: Path) -> dict[str, Any]:
    """A grid file's JSON object, its keys those of :data:`_GRID_KEYS`.

    Raises:
        CommandError: Missing, unreadable, not JSON, not an object, or unknown keys.
    """
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CommandError(f"grid file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CommandError(f"cannot read grid file {path}: {error}") from None
    except json.JSONDecodeError as error:
        raise CommandError(
            f"grid file {path} is not valid JSON: {error.msg} at line {error.lineno}"
        ) from None
    if not isinstance(data, dict):
        raise CommandError(f'grid file {path}: expected an object {{"base": ..., "grid": ...}}')
    unknown = set(data) - _GRID_KEYS
    if unknown:
        raise CommandError(
            f"grid file {path}: unknown keys {sorted(unknown)}; expected {sorted(_GRID_KEYS)}"
        )
    return data


def _grid_options(path: Path, data: dict[str, Any]) -> tuple[str, int | None]:
    """A grid file's ``improvement`` (default ``method=ane``; several comparisons separated by
    ``;``) and ``blocks`` (default none).

    Raises:
        CommandError: An improvement that is not ``FIELD=VALUE``, or blocks that are not a
            positive number of steps.
    """
    improvement = data.get("improvement", "method=ane")
    try:
        if not isinstance(improvement, str):
            raise CommandError("not a string")
        parse_improvements(improvement)
    except CommandError:
        raise CommandError(
            f'grid file {path}: "improvement" must be "FIELD=VALUE", several separated by ";" '
            f"(e.g. method=ane), got {improvement!r}"
        ) from None
    blocks = data.get("blocks")
    if not is_blocks(blocks):
        raise CommandError(
            f'grid file {path}: "blocks" must be a positive number of steps, got {blocks!r}'
        )
    return improvement, blocks


def load_grid(path: str | Path) -> Study:
    """A custom study from a JSON file ``{"base": {...}, "grid": {"field": [values, ...]}}``.

    ``description``, ``name``, ``improvement`` (``FIELD=VALUE``, the comparison its report
    gives by default; ``method=ane``) and ``blocks`` (steps per block of its report's per-run
    success table; none) are optional. Seeds come from ``--seeds``: ``seed`` is
    refused.

    Raises:
        CommandError: A missing or invalid file (one line saying what is wrong).
    """
    path = Path(path)
    data = _read_grid_file(path)
    base, grid = data.get("base", {}), data.get("grid", {})
    if not isinstance(base, dict):
        raise CommandError(f'grid file {path}: "base" must be an object of TrainConfig fields')
    grids = grid if isinstance(grid, list) and grid else [grid]
    if not all(isinstance(g, dict) for g in grids):
        raise CommandError(
            f'grid file {path}: "grid" must be an object field -> list of values, '
            "or a non-empty list of such objects"
        )
    _check_grids(path, base, grids)
    improvement, blocks = _grid_options(path, data)
    return Study(
        name=str(data.get("name") or f"grid:{path.name}"),
        description=str(data.get("description", f"custom grid {path}")),
        base=base,
        grid=grid,
        improvement=improvement,
        blocks=blocks,
    )


def _check_grids(path: Path, base: dict[str, Any], grids: list[dict[str, Any]]) -> None:
    names = _config_fields()
    for where, keys in (("base", base), *(("grid", g) for g in grids)):
        bad = sorted(set(keys) - names)
        if bad:
            raise CommandError(f"grid file {path}: unknown TrainConfig fields in {where}: {bad}")
        if "seed" in keys:
            raise CommandError(f"grid file {path}: seeds are given by --seeds, not in {where}")
    for g in grids:
        for key, values in g.items():
            if not isinstance(values, list) or not values:
                raise CommandError(f"grid file {path}: grid.{key} must be a non-empty list")
            if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
                raise CommandError(f"grid file {path}: grid.{key} repeats a value")
        both = sorted(set(base) & set(g))
        if both:
            raise CommandError(f"grid file {path}: {both} in both base and grid")


def resolve_study(spec: str) -> Study:
    """A preset by name, or a custom grid from a ``.json`` file.

    Raises:
        CommandError: Neither a preset nor a grid file.
    """
    if spec in PRESETS:
        return PRESETS[spec]
    if spec.endswith(".json") or Path(spec).is_file():
        return load_grid(spec)
    raise CommandError(
        f"unknown preset {spec!r}; expected one of {sorted(PRESETS)} or a grid file (.json)"
    )
