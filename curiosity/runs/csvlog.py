"""A run's metrics CSV: one row per rollout or evaluation, appended as it is written, so the
file is never rewritten while the run goes on; a resumed run first cuts it back to the step of
its checkpoint and then continues it."""

from __future__ import annotations

import csv
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from curiosity.errors import InputError, NoSuchFileError
from curiosity.io import atomic_output

log = logging.getLogger(__name__)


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
        reaches: With ``truncate_after``, the rows must reach that step exactly (one row per
            step of the checkpoints, as ``ane train`` writes them): else an error.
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
        reaches: bool = False,
    ) -> None:
        self.path = path
        self.fields = tuple(fields)
        self.step = step
        self.format = format
        if truncate_after is not None and path.exists():
            self._truncate(truncate_after, reaches)
        elif truncate_after and reaches:
            raise NoSuchFileError(
                f"{path} is missing; the checkpoint the run continues from "
                f"is at step {truncate_after:,}"
            )

    def _truncate(self, step: int, reaches: bool) -> None:
        """Drop the rows after ``step`` (the file is replaced atomically).

        A last row cut short (no line end: the run was killed while writing it) is dropped with
        a warning; any other row that is not a complete row of the file is an error, and so,
        with ``reaches``, are rows missing before ``step``.
        """
        rows, torn = _rows(self.path, self.step)
        if torn:
            log.warning(
                "%s: dropped its last row, which was cut short (the run stopped while writing it)",
                self.path,
            )
        kept = [row for _, row in rows if int(float(row[self.step])) <= step]
        if reaches and step > 0 and (not kept or int(float(kept[-1][self.step])) != step):
            end = f"ends at step {int(float(kept[-1][self.step])):,}" if kept else "has no rows"
            raise InputError(
                f"{self.path} {end} but the checkpoint the run continues from is at "
                f"step {step:,} (rows are missing); start a new run"
            )
        with atomic_output(self.path) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.fields)
            writer.writeheader()
            writer.writerows(kept)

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


def _rows(path: Path, step: str | None) -> tuple[list[tuple[int, dict[str, str]]], bool]:
    """``(line number, row)`` of each complete row of a metrics CSV (with a number in its
    ``step`` column, if given), and whether a last row cut short (no line end) was left out.

    Raises:
        FileNotFoundError: No such file.
        ValueError: The file is not UTF-8 CSV (with a ``step`` column), or a row other than
            the last is incomplete or has no number in ``step`` (the message names the file).
    """
    try:
        lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    except UnicodeDecodeError as error:
        message = f"{path} is not UTF-8 text (byte {error.start:,}); it is corrupt"
        raise InputError(message) from None
    torn = len(lines) > 1 and not lines[-1].endswith(("\n", "\r"))
    if torn:
        lines.pop()
    try:
        table = list(csv.reader(lines))
    except csv.Error as error:
        raise InputError(f"{path} is not a readable CSV file: {error}") from None
    if not table:
        raise InputError(f"{path} is empty (not even a header); it is corrupt")
    if step is not None and step not in table[0]:
        raise InputError(f"{path} has no {step!r} column in its header; it is corrupt")
    header = table[0]
    column = None if step is None else header.index(step)
    rows = []
    for number, cells in enumerate(table[1:], start=2):
        if len(cells) != len(header) or (column is not None and not _is_number(cells[column])):
            what = "" if step is None else f" with a number in {step!r}"
            raise InputError(
                f"{path} line {number} is not a complete row of {len(header)} "
                f"columns{what}; it is corrupt"
            )
        rows.append((number, dict(zip(header, cells, strict=True))))
    return rows, torn


def _is_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a metrics CSV as floats (empty cells as NaN).

    Raises:
        FileNotFoundError: No such file.
        ValueError: A corrupt file, or a cell that is not a number (the message names the file).
    """
    rows = []
    for number, row in _rows(path, None)[0]:
        try:
            rows.append({k: float(v) if v != "" else float("nan") for k, v in row.items()})
        except ValueError:
            raise InputError(f"{path} line {number} holds a cell that is not a number") from None
    return rows
