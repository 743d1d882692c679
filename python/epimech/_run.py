"""Whole runs of the wound protocol: ``run()``, ``resume()``, the ``Run`` they return and
``load_run()``."""

from __future__ import annotations

import csv
import os
import warnings
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from . import _args, _epimech
from ._config import inputs
from ._epimech import SimulationError

#: Columns of ``timeseries.csv`` that hold counts (the others are floats, and ``phase``).
_INT_COLUMNS = ("n_remodel", "newton_iterations")


def read_series(path: "str | os.PathLike[str]") -> Dict[str, Any]:
    """A measured A(t) file (CSV ``time_min, area_percent[, std_percent]``), or
    ``"embedded"`` (the series built in), as arrays:
    ``time_s``, ``wound_area_rel`` (1.0 = 100 %) and ``std`` (or None)."""
    t, v, s = _epimech.read_series(os.fspath(path))
    return {"time_s": t, "wound_area_rel": v, "std": s}


class Run:
    """A finished (or stopped) run of the wound protocol.

    ``timeseries``: dict of numpy arrays, one entry per step (the columns of
    ``timeseries.csv``; preconditioning rows have their own clock, ``time_s`` from the
    start of preconditioning, and ``phase`` = "precondition"). ``summary``: dict (as
    ``summary.toml``'s ``[result]``). ``snapshots``: list of dicts of arrays (see
    ``Session.snapshot``; empty for a run read by ``load_run``). ``config``: the
    configuration used. ``out``: the output folder or None. ``warnings``: what did not
    fail the run (e.g. a picture not drawn).
    """

    def __init__(self, raw: Dict[str, Any], out: Optional[str]):
        ts = dict(raw["timeseries"])
        ts["phase"] = np.asarray(ts["phase"], dtype=str)
        self.timeseries: Dict[str, np.ndarray] = ts
        self.summary: Dict[str, Any] = raw["summary"]
        self.snapshots: List[Dict[str, Any]] = raw["snapshots"]
        self.config: Dict[str, Dict[str, Any]] = raw["config"]
        self.warnings: List[str] = list(raw["warnings"])
        self.out = out

    @property
    def completed(self) -> bool:
        return bool(self.summary["completed"])

    def closure_curve(self) -> Tuple[np.ndarray, np.ndarray]:
        """(time after ablation [s], A(t)/A_ref) from ablation on, A_ref the area
        ``protocol.normalisation`` names: A(t_ab) (the default) or the ablated cells' own
        area A_cells."""
        ts = self.timeseries
        post = ts["phase"] != "precondition"
        return ts["time_s"][post], ts["wound_area_rel"][post]

    def to_pandas(self) -> Any:
        """The time series as a pandas DataFrame (needs pandas: ``./python[pandas]``)."""
        return _args.pandas("Run.to_pandas()").DataFrame(self.timeseries)

    def __repr__(self) -> str:
        s = self.summary
        closed = s.get("closure_time_s")
        closure = f"closed at {closed:.0f} s" if closed is not None else s["stop_reason"]
        return f"<epimech.Run: {s['cells']} cells, {len(self.timeseries['time_s'])} steps, {closure}>"


def stop_message(reason: str) -> str:
    """"the run stopped: why", once: the summary's reasons already start "stopped: "."""
    prefix = "stopped: "
    return f"the run stopped: {reason[len(prefix):] if reason.startswith(prefix) else reason}"


def run(
    config: Any = None,
    out: "str | os.PathLike[str] | None" = None,
    *,
    snapshot_every: Optional[int] = None,
    raise_on_stop: bool = True,
    force: bool = False,
    **overrides: Any,
) -> Run:
    """Runs the wound protocol (precondition, ablate, recoil, purse string, closure).

    With ``out`` every output of ``epimech run`` is written there (time series, summary,
    VTK, pictures, closure.gif); without it nothing is written. A folder holding an
    earlier run is refused unless ``force=True`` (``--force``: the earlier run's files
    are removed first). ``snapshot_every``: keep a snapshot every this many steps after
    ablation (and the last; default ``output.snapshot_every``; 0 = none). A run that
    stops before its end raises ``SimulationError`` whose ``.run`` is the partial Run,
    unless ``raise_on_stop=False``; Ctrl-C raises ``KeyboardInterrupt`` whose ``.run`` is
    the run up to the step where it stopped. A preconditioning that does not reach its
    steady state is a ``RuntimeWarning``.
    """
    file, pairs = inputs(config, overrides)
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a path, not {type(out).__name__}")
    if not isinstance(force, bool):
        raise TypeError(f"force must be True or False, not {force!r}")
    if snapshot_every is None:
        snapshot_every = _epimech.resolve_config(file, pairs)["output"]["snapshot_every"]
    snapshot_every = _args.count("snapshot_every", snapshot_every)
    out_s = None if out is None else os.fspath(out)
    raw = _epimech.run(file, pairs, out_s, snapshot_every, force)
    return _finished(Run(raw, out_s), raw["interrupt"], raise_on_stop)


def resume(
    out: "str | os.PathLike[str]",
    *,
    snapshot_every: Optional[int] = None,
    raise_on_stop: bool = True,
) -> Run:
    """Goes on with the run in ``out`` that Ctrl-C stopped (or a kill), from its
    checkpoint (``checkpoint.cbor``) and with the configuration it stored
    (``out/config.toml``): ``epimech run --resume out``. Its files end as an uninterrupted
    run's, and the Run's ``timeseries`` is the whole run's; ``snapshots`` are those after
    the checkpoint (every ``snapshot_every`` steps, default ``output.snapshot_every``). A
    run that has ended, a missing or damaged checkpoint, or one whose configuration
    changed raises ``ValueError`` (naming the file); a stop and Ctrl-C as in ``run()``.
    """
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a path, not {type(out).__name__}")
    out_s = os.fspath(out)
    if snapshot_every is None:
        config = os.path.join(out_s, "config.toml")
        snapshot_every = _epimech.resolve_config(config, [])["output"]["snapshot_every"]
    snapshot_every = _args.count("snapshot_every", snapshot_every)
    raw = _epimech.resume(out_s, snapshot_every)
    return _finished(Run(raw, out_s), raw["interrupt"], raise_on_stop)


def _finished(result: Run, interrupt: Any, raise_on_stop: bool) -> Run:
    """``result``, or the interrupt or the stop raised with it as ``.run``; the run's
    warnings as RuntimeWarnings."""
    if interrupt is not None:
        interrupt.run = result
        raise interrupt
    for w in result.warnings:
        warnings.warn(w, RuntimeWarning, stacklevel=3)
    warn_unsteady(result.summary, result.config, stacklevel=4)
    if raise_on_stop and not result.completed:
        err = SimulationError(stop_message(result.summary["stop_reason"]))
        err.run = result
        raise err
    return result


def warn_unsteady(summary: Dict[str, Any], config: Dict[str, Any], stacklevel: int) -> None:
    """The CLI's warning for a wound made in a tissue that was still relaxing."""
    pre_max = config["protocol"]["precondition_max"]
    if pre_max > 0 and summary.get("steps", 1) > 0 and not summary["precondition_converged"]:
        warnings.warn(
            "preconditioning did not reach a steady state within protocol.precondition_max = "
            f"{pre_max} s (strain deviation {summary['precondition_strain_deviation']:.3g}); "
            "the tissue was still relaxing",
            RuntimeWarning,
            stacklevel=stacklevel,
        )


def _read_timeseries(path: str) -> Dict[str, Any]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file (no header)")
    header, body = rows[0], rows[1:]
    cols: Dict[str, Any] = {}
    for i, name in enumerate(header):
        values = [r[i] for r in body]
        if name == "phase":
            cols[name] = values
        elif name in _INT_COLUMNS:
            cols[name] = np.array([int(v) for v in values], dtype=np.int64)
        else:
            cols[name] = np.array([float(v) for v in values], dtype=float)
    return cols


def load_run(dir: "str | os.PathLike[str]") -> Run:
    """A run's folder as ``epimech run`` (the CLI, ``run(out=…)`` or a sweep) wrote it,
    as a ``Run``: time series, summary and configuration (no snapshots; the VTK files
    are in ``dir/vtk``)."""
    d = os.fspath(dir)
    if not os.path.isdir(d):
        raise FileNotFoundError(2, f"load_run: {d!r} is not a folder", d)
    summary, config = _epimech.read_summary(d)
    ts = _read_timeseries(os.path.join(d, "timeseries.csv"))
    raw = {"timeseries": ts, "summary": summary, "snapshots": [], "config": config, "warnings": []}
    return Run(raw, d)
