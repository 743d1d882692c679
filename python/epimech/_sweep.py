"""Sweeps from Python: ``sweep()``, ``merge()`` and the ``SweepResult`` table."""

from __future__ import annotations

import csv
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _args, _epimech

#: Values that stand for "no number" in a numeric column of ``sweep.csv``.
_NO_NUMBER = ("", "not_closed")


class SweepError(RuntimeError):
    """A sweep or merge that the CLI would end with a non-zero exit: every member failed,
    or members are in none of the merged folders. ``.result`` is the SweepResult (its
    table is written all the same)."""

    result: "SweepResult"


def _column(values: List[str]) -> np.ndarray:
    """A column of ``sweep.csv`` as one numpy array: bool, float (NaN for no number) or
    str. A column is numeric if every value is a number or "none" (blank, ``not_closed``)
    and not all are blank, so an empty ``reason`` column stays text."""
    if values and all(v in ("true", "false") for v in values):
        return np.array([v == "true" for v in values], dtype=bool)
    numbers = []
    for v in values:
        if v in _NO_NUMBER:
            numbers.append(np.nan)
            continue
        try:
            numbers.append(float(v))
        except ValueError:
            return np.array(values, dtype=str)
    if values and all(v == "" for v in values):
        return np.array(values, dtype=str)
    return np.array(numbers, dtype=float)


class SweepResult:
    """A sweep's table (``sweep.csv`` or a shard's): ``table`` maps each column to one
    numpy array (``index`` int, else float with NaN for "none", bool, or str); ``failed``
    counts runs that failed, ``missing`` members found in no merged folder (not counted as
    failed), ``ran`` the runs computed by this call (the others were read back);
    ``to_pandas()``."""

    def __init__(self, raw: Dict[str, Any]):
        self.path = os.fspath(raw["table"])
        self.missing: int = raw["missing"]
        #: Runs computed by this call (the others were read back from ``out``).
        self.ran: int = raw["ran"]
        self.failed: int = raw["failed"]
        self.warnings: List[str] = list(raw["warnings"])
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        self.columns: List[str] = header
        self.table: Dict[str, np.ndarray] = {
            h: _column([r[i] for r in body]) for i, h in enumerate(header)
        }
        if body:
            # A member's index is a count, never missing; the other numeric columns may
            # be (NaN for a failed member) or be floats written without a decimal point.
            self.table["index"] = self.table["index"].astype(np.int64)

    def __len__(self) -> int:
        return len(self.table["index"])

    def to_pandas(self) -> Any:
        """The table as a DataFrame with the same column types as ``table``."""
        return _args.pandas("SweepResult.to_pandas()").DataFrame(self.table, columns=self.columns)

    def __repr__(self) -> str:
        return (
            f"<epimech.SweepResult: {len(self)} rows, {self.failed} failed, "
            f"{self.missing} missing, {self.path}>"
        )


def _spec(spec: Any) -> Any:
    return os.fspath(spec) if isinstance(spec, os.PathLike) else spec


def _raise_if_failed(result: SweepResult, what: str) -> SweepResult:
    """Raises where the CLI exits 1: a merge with missing members, a sweep whose every
    member failed."""
    why = []
    if result.missing:
        why.append(f"{result.missing} members are in none of the merged folders")
    if what == "sweep" and len(result) and result.failed == len(result):
        why.append(f"every run failed ({result.failed}); see the reasons in {result.path}")
    if why:
        err = SweepError(f"{what}: " + "; ".join(why))
        err.result = result
        raise err
    return result


def sweep(
    spec: Any,
    out: "str | os.PathLike[str]" = "out/sweep",
    jobs: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
) -> SweepResult:
    """Runs a sweep (a TOML file as ``epimech sweep`` reads, or a dict of that layout:
    ``{"name": ..., "base": {...}, "parameter": [{"key": ..., "values": [...]}]}``) into
    ``out``; resumable. ``jobs``: worker threads (≥ 1; default every core).
    ``shard=(i, n)`` runs only members i, i+n, …; join with merge(). Raises
    ``SweepError`` when every run failed (as the CLI exits 1)."""
    if jobs is not None:
        jobs = _args.count("jobs", jobs, minimum=1)
    if shard is not None:
        i, n = _shard(shard)
        shard = (i, n)
    result = SweepResult(_epimech.sweep(_spec(spec), os.fspath(out), jobs, shard))
    return _raise_if_failed(result, "sweep")


def _shard(shard: Any) -> Tuple[int, int]:
    try:
        i, n = shard
    except (TypeError, ValueError):
        raise TypeError(f"shard must be a pair (i, n), not {shard!r}") from None
    i = _args.count("shard[0]", i)
    n = _args.count("shard[1]", n, minimum=1)
    if i >= n:
        raise ValueError(f"shard = ({i}, {n}): i must be < n")
    return i, n


def merge(spec: Any, dirs: Sequence["str | os.PathLike[str]"], out: "str | os.PathLike[str]") -> SweepResult:
    """Joins the shards' folders into ``out`` as one sweep (``sweep.csv`` and pictures).
    Raises ``SweepError`` (after writing everything) when members are in none of the
    folders, as the CLI exits 1."""
    if isinstance(dirs, (str, os.PathLike)):
        raise TypeError("dirs must be a list of folders, not one path")
    result = SweepResult(_epimech.merge(_spec(spec), [os.fspath(d) for d in dirs], os.fspath(out)))
    return _raise_if_failed(result, "merge")
