"""A run's metrics CSV: one row per rollout or evaluation, appended as it is written, so the
file is never rewritten while the run goes on; a resumed run first cuts it back to the step of
its checkpoint and then continues it."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from curiosity.io import atomic_output


def compact(value: Any) -> Any:
    """A float to six significant digits (NaN: an empty cell); other values as they are.

    Example:
        >>> compact(2 / 3), compact(float("nan")), compact(7)
        ('0.666667', '', 7)
    """
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return value


class CsvLog:
    """Appends rows of fixed columns to a CSV file (with its header when the file is new).

    Args:
        path: The CSV file.
        fields: Its columns, in order; a row may leave some out (empty cells), not add others.
        step: The column that orders the rows (such as ``timesteps`` or ``step``).
        truncate_after: Resuming from this step: rows of a later step (written after the
            checkpoint the run continues from) are dropped first. None: the file is kept.
        format: How a value is written (for example :func:`compact`); None: as ``csv``
            writes it.

    Example:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "metrics.csv"
        >>> log = CsvLog(path, ("step", "loss"), step="step")
        >>> for step in (1, 2, 3):
        ...     log.append({"step": step, "loss": 1 / step})
        >>> _ = CsvLog(path, ("step", "loss"), step="step", truncate_after=2)
        >>> path.read_text().splitlines()
        ['step,loss', '1,1.0', '2,0.5']
    """

    def __init__(
        self,
        path: Path,
        fields: Sequence[str],
        *,
        step: str,
        truncate_after: int | None = None,
        format: Callable[[Any], Any] | None = None,
    ) -> None:
        self.path = path
        self.fields = tuple(fields)
        self.step = step
        self.format = format
        if truncate_after is not None and path.exists():
            self._truncate(truncate_after)

    def _truncate(self, step: int) -> None:
        """Drop the rows after ``step`` (the file is replaced atomically)."""
        with self.path.open() as f:
            rows = [r for r in csv.DictReader(f) if int(float(r[self.step])) <= step]
        with atomic_output(self.path) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.fields)
            writer.writeheader()
            writer.writerows(rows)

    def append(self, row: Mapping[str, Any]) -> None:
        """Append one row.

        Raises:
            ValueError: The row has a column the log does not.
        """
        unknown = [k for k in row if k not in self.fields]
        if unknown:
            raise ValueError(f"{self.path.name} has no column {', '.join(unknown)}")
        new = not self.path.exists()
        fmt = self.format or (lambda value: value)
        with self.path.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.fields)
            if new:
                writer.writeheader()
            writer.writerow({k: fmt(row.get(k)) for k in self.fields})


def read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a metrics CSV as floats (empty cells as NaN)."""
    with path.open() as f:
        return [
            {k: float(v) if v != "" else float("nan") for k, v in r.items()}
            for r in csv.DictReader(f)
        ]
