"""The paper's studies (figures 3-6 and appendix C) as sweep presets, and custom JSON grids.

A study is a base ``TrainConfig`` dict (on top of the config's defaults) and a grid: every
combination of the grid's values is one configuration, trained once per seed. Grid fields keep
their order: it is the order of the fields in the run names (``task=goal,method=ane``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from curiosity.errors import CommandError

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
        grid: Field -> values; the configurations are the grid's cartesian product.
        needs_vqa: Whether the study needs a VQA checkpoint (``--vqa``).
    """

    name: str
    description: str
    base: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list[Any]] = field(default_factory=dict)
    needs_vqa: bool = False

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "description": self.description, "base": self.base,
                "grid": self.grid, "needs_vqa": self.needs_vqa}  # fmt: skip


PRESETS: dict[str, Study] = {
    s.name: s
    for s in (
        Study("sparsity", "figure 3: PPO, ICM, RND and Ask & Explore on the dense and the sparse "
              "task", {}, {"task": TASKS, "method": ["ppo", "icm", "rnd", "ane"]}),
        Study("complexity", "figure 4: Ask & Explore with one-, two- and three-hop questions",
              {"method": "ane"}, {"task": TASKS, "hops": [1, 2, 3]}),
        Study("density", "figure 5 (appendix C.1): Ask & Explore with n questions per step",
              {"method": "ane"}, {"task": TASKS, "questions_per_step": [1, 2, 4, 8]}),
        Study("vqa", "figure 6 (appendix C.2): Ask & Explore with ground-truth vs learned (VQA) "
              "answers", {"method": "ane"}, {"task": TASKS, "answers": ["oracle", "vqa"]},
              needs_vqa=True),
        Study("exploration", "appendix C.3: pure exploration (intrinsic reward only) with ICM, "
              "RND and Ask & Explore", {"intrinsic_only": True},
              {"task": TASKS, "method": ["icm", "rnd", "ane"]}),
    )
}  # fmt: skip

_GRID_KEYS = {"base", "grid", "description", "name"}


def _config_fields() -> set[str]:
    from curiosity.training.config import TrainConfig

    return {f.name for f in fields(TrainConfig)}


def load_grid(path: str | Path) -> Study:
    """A custom study from a JSON file ``{"base": {...}, "grid": {"field": [values, ...]}}``.

    ``description`` and ``name`` are optional. Seeds come from ``--seeds``: ``seed`` is refused.

    Raises:
        CommandError: A missing or invalid file (one line saying what is wrong).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise CommandError(f"grid file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise CommandError(f"cannot read grid file {path}: {error}") from None
    except json.JSONDecodeError as error:
        raise CommandError(f"grid file {path} is not valid JSON: {error.msg} at line "
                           f"{error.lineno}") from None  # fmt: skip
    if not isinstance(data, dict):
        raise CommandError(f'grid file {path}: expected an object {{"base": ..., "grid": ...}}')
    unknown = set(data) - _GRID_KEYS
    if unknown:
        raise CommandError(f"grid file {path}: unknown keys {sorted(unknown)}; expected "
                           f"{sorted(_GRID_KEYS)}")  # fmt: skip
    base, grid = data.get("base", {}), data.get("grid", {})
    if not isinstance(base, dict):
        raise CommandError(f'grid file {path}: "base" must be an object of TrainConfig fields')
    if not isinstance(grid, dict):
        raise CommandError(f'grid file {path}: "grid" must be an object field -> list of values')
    names = _config_fields()
    for where, keys in (("base", base), ("grid", grid)):
        bad = sorted(set(keys) - names)
        if bad:
            raise CommandError(f"grid file {path}: unknown TrainConfig fields in {where}: {bad}")
        if "seed" in keys:
            raise CommandError(f"grid file {path}: seeds are given by --seeds, not in {where}")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise CommandError(f"grid file {path}: grid.{key} must be a non-empty list")
        if len({json.dumps(v, sort_keys=True) for v in values}) != len(values):
            raise CommandError(f"grid file {path}: grid.{key} repeats a value")
    both = sorted(set(base) & set(grid))
    if both:
        raise CommandError(f"grid file {path}: {both} in both base and grid")
    return Study(name=str(data.get("name") or f"grid:{path.name}"),
                 description=str(data.get("description", f"custom grid {path}")),
                 base=base, grid=grid)  # fmt: skip


def resolve_study(spec: str) -> Study:
    """A preset by name, or a custom grid from a ``.json`` file.

    Raises:
        CommandError: Neither a preset nor a grid file.
    """
    if spec in PRESETS:
        return PRESETS[spec]
    if spec.endswith(".json") or Path(spec).is_file():
        return load_grid(spec)
    raise CommandError(f"unknown preset {spec!r}; expected one of {sorted(PRESETS)} or a grid "
                       "file (.json)")  # fmt: skip
