"""A run directory: what it holds and how it is created, checked and written."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path
from typing import Any

from curiosity.io import atomic_output
from curiosity.training.callback import METRIC_FIELDS

CONFIG = "config.json"
METADATA = "metadata.json"
METRICS = "metrics.csv"
STATUS = "status.json"
POLICY = "policy.zip"
CHECKPOINT = "checkpoint"
CHECKPOINT_MARKER = "state.json"
"""The file of ``checkpoint/`` written last: its presence marks a complete checkpoint."""


def prepare(run_dir: Path, *, resume: bool, force: bool) -> None:
    """Create ``run_dir`` for a new run, or check it can be resumed.

    Raises:
        FileExistsError: A new run into a non-empty directory without ``force``.
        FileNotFoundError: ``resume`` without a resumable checkpoint.
    """
    if resume:
        if not (run_dir / CONFIG).is_file():
            raise FileNotFoundError(
                f"{run_dir} is not a run directory (no {CONFIG}); cannot resume"
            )
        checkpoint = run_dir / CHECKPOINT
        if (checkpoint / "state.pkl").is_file() and not (checkpoint / CHECKPOINT_MARKER).is_file():
            raise ValueError(
                f"{run_dir} was written by an older version (a pickled checkpoint, which is not "
                "loaded because unpickling a file can run code); start a new run"
            )
        if not (checkpoint / CHECKPOINT_MARKER).is_file():
            raise FileNotFoundError(f"{run_dir} has no checkpoint yet; cannot resume")
        return
    if run_dir.exists() and any(run_dir.iterdir()):
        if not force:
            raise FileExistsError(
                f"run directory {run_dir} already exists; pass --force to overwrite it or "
                "--resume to continue it"
            )
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically."""
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=str) + "\n")


def read_json(path: Path) -> Any:
    """Read JSON with a one-line error for a missing or broken file."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"missing {path}") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"{path} is not valid JSON: {error.msg}") from None


class MetricsWriter:
    """Appends one CSV row per rollout (append mode, so a resumed run continues the file)."""

    def __init__(self, path: Path, truncate_after: int | None = None) -> None:
        self.path = path
        if truncate_after is not None and path.exists():
            self._truncate(truncate_after)

    def _truncate(self, timesteps: int) -> None:
        """Drop rows written after the checkpoint a resumed run continues from."""
        with self.path.open() as f:
            rows = [r for r in csv.DictReader(f) if int(float(r["timesteps"])) <= timesteps]
        with atomic_output(self.path) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
            writer.writeheader()
            writer.writerows(rows)

    def __call__(self, row: dict[str, Any]) -> None:
        new = not self.path.exists()
        with self.path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=METRIC_FIELDS)
            if new:
                writer.writeheader()
            writer.writerow({k: _fmt(row.get(k)) for k in METRIC_FIELDS})


def _fmt(value: Any) -> Any:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return value


def read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a metrics CSV as floats (empty cells as NaN)."""
    with path.open() as f:
        return [{k: float(v) if v != "" else float("nan") for k, v in r.items()}
                for r in csv.DictReader(f)]  # fmt: skip
