"""epimech from Python: the hybrid cell-centre/vertex wound-healing model of Mosaffa et al.

    import epimech
    run = epimech.run(**{"material.eps_w": 3.0})      # the wound protocol
    t, a = run.closure_curve()                         # A(t)/A(t_ab) after ablation
    run.summary["closure_time_s"], run.to_pandas()     # figures and the time series

Configurations are nested dicts with the keys of ``epimech config`` (``default_config()``).
Every function that takes one accepts ``config`` as None (the embedded default, paper
Table 1), a path to a TOML file, or a (partial) nested dict, and overrides as keyword
arguments: dotted keys through ``**{"material.eps_w": 3.0}``, ``material__eps_w=3.0``, or
a section dict ``material={"eps_w": 3.0}``. Everything is validated before anything
runs: a wrong key or value raises ``ValueError`` naming both, a value of the wrong kind
``TypeError``, a missing file ``FileNotFoundError``; a run that stops raises
``SimulationError`` (with the partial run as ``.run``). Long calls release the GIL and
honour Ctrl-C (``KeyboardInterrupt``; files written so far are kept).
"""

from __future__ import annotations

import csv
import os
import warnings
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _epimech
from ._epimech import SimulationError, __version__, config_keys, default_toml

__all__ = [
    "Run",
    "Session",
    "SimulationError",
    "SweepResult",
    "config_keys",
    "config_to_toml",
    "default_config",
    "default_toml",
    "diagnose",
    "merge",
    "read_series",
    "resolve_config",
    "run",
    "sweep",
    "__version__",
]



def default_config() -> Dict[str, Dict[str, Any]]:
    """The default configuration as a nested dict: ``{section: {field: value}}``."""
    return _epimech.default_config()


def _flatten(d: Dict[str, Any], where: str) -> List[Tuple[str, Any]]:
    out: List[Tuple[str, Any]] = []
    for k, v in d.items():
        if not isinstance(k, str):
            raise TypeError(f"{where}: configuration keys are strings, got {k!r}")
        k = k.replace("__", ".")
        if "." not in k and isinstance(v, dict):
            for f, x in v.items():
                if not isinstance(f, str):
                    raise TypeError(f"{where}: key {k}.{f!r} is not a string")
                out.append((f"{k}.{f}", x))
        else:
            # A key without a dot is passed on so that the error lists the sections.
            out.append((k, v))
    return out


def _inputs(config: Any, overrides: Dict[str, Any]) -> Tuple[Optional[str], List[Tuple[str, Any]]]:
    """(TOML file or None, [(dotted key, value)]) of a config argument and overrides."""
    if config is None:
        file, pairs = None, []
    elif isinstance(config, (str, os.PathLike)):
        file, pairs = os.fspath(config), []
    elif isinstance(config, dict):
        file, pairs = None, _flatten(config, "config")
    else:
        raise TypeError(
            f"config must be None, a path to a TOML file or a dict, not {type(config).__name__}"
        )
    pairs += _flatten(overrides, "override")
    for key, value in pairs:
        if key == "output.data_file" and isinstance(value, (str, os.PathLike)) and os.fspath(value):
            # Set on purpose, so a missing or malformed file is an error, not a warning.
            path = os.fspath(value)
            if not os.path.isfile(path):
                raise FileNotFoundError(2, f"output.data_file = {path!r}: no such file", path)
            _epimech.read_series(path)
    return file, pairs


def resolve_config(config: Any = None, **overrides: Any) -> Dict[str, Dict[str, Any]]:
    """The full, validated configuration that ``run(config, **overrides)`` would use."""
    return _epimech.resolve_config(*_inputs(config, overrides))


def config_to_toml(config: Any = None, **overrides: Any) -> str:
    """The resolved configuration as commented TOML, for ``epimech run FILE``."""
    return _epimech.config_to_toml(*_inputs(config, overrides))


def read_series(path: "str | os.PathLike[str]") -> Dict[str, Any]:
    """A measured A(t) file (CSV ``time_min, area_percent[, std_percent]``) as arrays:
    ``time_s``, ``wound_area_rel`` (1.0 = 100 %) and ``std`` (or None)."""
    t, v, s = _epimech.read_series(os.fspath(path))
    return {"time_s": t, "wound_area_rel": v, "std": s}


class Run:
    """A finished (or stopped) run of the wound protocol.

    ``timeseries``: dict of numpy arrays, one entry per step (the columns of
    ``timeseries.csv``; preconditioning rows have their own clock, ``time_s`` from the start of
    preconditioning, and ``phase`` = "precondition"). ``summary``: dict
    (as ``summary.toml``'s ``[result]``). ``snapshots``: list of dicts of arrays (see
    ``Session.snapshot``). ``config``: the configuration used. ``out``: the output folder
    or None. ``warnings``: what did not fail the run (e.g. a picture not drawn).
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
        """(time after ablation [s], A(t)/A(t_ab)) from ablation on."""
        ts = self.timeseries
        post = ts["phase"] != "precondition"
        return ts["time_s"][post], ts["wound_area_rel"][post]

    def to_pandas(self):
        """The time series as a pandas DataFrame (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Run.to_pandas() needs pandas: pip install pandas") from e
        return pd.DataFrame(self.timeseries)

    def __repr__(self) -> str:
        s = self.summary
        closure = (
            f"closed at {s['closure_time_s']:.0f} s" if s.get("closure_time_s") is not None else s["stop_reason"]
        )
        return f"<epimech.Run: {s['cells']} cells, {len(self.timeseries['time_s'])} steps, {closure}>"


def run(
    config: Any = None,
    out: "str | os.PathLike[str] | None" = None,
    *,
    snapshot_every: Optional[int] = None,
    raise_on_stop: bool = True,
    **overrides: Any,
) -> Run:
    """Runs the wound protocol (precondition, ablate, recoil, purse string, closure).

    With ``out`` every output of ``epimech run`` is written there (time series, summary,
    VTK, pictures, closure.gif); without it nothing is written. ``snapshot_every``: keep a
    snapshot every this many steps after ablation (and the last; default
    ``output.snapshot_every``; 0 = none). A run that stops before its end raises
    ``SimulationError`` whose ``.run`` is the partial Run, unless ``raise_on_stop=False``.
    """
    file, pairs = _inputs(config, overrides)
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a path, not {type(out).__name__}")
    if snapshot_every is None:
        snapshot_every = _epimech.resolve_config(file, pairs)["output"]["snapshot_every"]
    if not isinstance(snapshot_every, int) or isinstance(snapshot_every, bool) or snapshot_every < 0:
        raise ValueError(f"snapshot_every = {snapshot_every!r} must be an integer ≥ 0")
    out_s = None if out is None else os.fspath(out)
    raw = _epimech.run(file, pairs, out_s, snapshot_every)
    result = Run(raw, out_s)
    for w in result.warnings:
        warnings.warn(w, RuntimeWarning, stacklevel=2)
    if raise_on_stop and not result.completed:
        err = SimulationError(f"the run stopped: {result.summary['stop_reason']}")
        err.run = result
        raise err
    return result


class Session:
    """A tissue built from a configuration and stepped by the caller.

        s = epimech.Session(**{"tissue.rings": 6})
        s.precondition(); s.ablate()
        for _ in range(24): s.step(10.0)                 # recoil
        s.purse_string(eps=3.0)                           # ε_w, from now on
        while s.wound_area_rel > 0.05: s.step(10.0, remodel=True)

    Arrays (``positions``, ``centres``, ``areas``, ``tensions``, ``bar_kind``) are fresh
    copies. A step that cannot be taken raises ``SimulationError``.
    """

    def __init__(self, config: Any = None, **overrides: Any):
        self._s = _epimech.Session(*_inputs(config, overrides))

    def precondition(self) -> Dict[str, Any]:
        """Relax to the homeostatic state as the protocol does; dict of what it took."""
        return self._s.precondition()

    def ablate(self, centre: Optional[Sequence[float]] = None, radius: Optional[float] = None) -> int:
        """Remove the cells inside the circle (default: the ``wound`` section) and solve
        the elastic response; returns the number of cells removed."""
        c = None if centre is None else (float(centre[0]), float(centre[1]))
        return self._s.ablate(c, None if radius is None else float(radius))

    def step(self, dt: float, remodel: bool = False) -> Dict[str, Any]:
        """Advance by ``dt`` seconds; with ``remodel`` the connectivity follows."""
        return self._s.step(float(dt), bool(remodel))

    def remodel(self) -> Dict[str, Any]:
        return self._s.remodel()

    def purse_string(self, on: bool = True, eps: Optional[float] = None) -> None:
        """Switch the purse string on (at ``eps_w``, or ``eps``) or off."""
        self._s.purse_string(bool(on), None if eps is None else float(eps))

    @property
    def eps_w(self) -> float:
        """Purse-string contractility ε_w; may be changed between steps."""
        return self._s.eps_w

    @eps_w.setter
    def eps_w(self, value: float) -> None:
        self._s.eps_w = float(value)

    def set_area_scale(self, scale: float) -> None:
        self._s.set_area_scale(float(scale))

    def energies(self) -> Tuple[float, float]:
        """(elastic W_E, area W_A)."""
        return self._s.energies()

    def snapshot(self) -> Dict[str, Any]:
        """Geometry, bars (endpoints, kind, tension, strain), cells and wound as arrays."""
        return self._s.snapshot()

    def config(self) -> Dict[str, Dict[str, Any]]:
        return self._s.config()

    def __getattr__(self, name: str) -> Any:
        # Read-only state: time, ablated, wound_area, wound_area_rel, n_remodel, n_cells,
        # positions, centres, areas, tensions, bar_kind, wound_edge_tension,
        # purse_contractility.
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._s, name)

    def __repr__(self) -> str:
        return repr(self._s)


def _column(values: List[str]) -> Any:
    if values and all(v in ("true", "false") for v in values):
        return np.array([v == "true" for v in values])
    numbers = []
    for v in values:
        if v in ("", "not_closed"):
            numbers.append(np.nan)
            continue
        try:
            numbers.append(float(v))
        except ValueError:
            return values
    return np.array(numbers)


class SweepResult:
    """A sweep's table (``sweep.csv`` or a shard's) as columns; ``to_pandas()``."""

    def __init__(self, raw: Dict[str, Any]):
        self.path = os.fspath(raw["table"])
        self.failed: int = raw["failed"]
        self.missing: int = raw.get("missing", 0)
        self.warnings: List[str] = list(raw["warnings"])
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        self.columns: List[str] = header
        self.table: Dict[str, Any] = {
            h: _column([r[i] for r in body]) for i, h in enumerate(header)
        }

    def __len__(self) -> int:
        return len(self.table["index"])

    def to_pandas(self):
        import pandas as pd

        return pd.read_csv(self.path)

    def __repr__(self) -> str:
        return f"<epimech.SweepResult: {len(self)} rows, {self.failed} failed, {self.path}>"


def sweep(
    spec: Any,
    out: "str | os.PathLike[str]" = "out/sweep",
    jobs: Optional[int] = None,
    shard: Optional[Tuple[int, int]] = None,
) -> SweepResult:
    """Runs a sweep (a TOML file as ``epimech sweep`` reads, or a dict of that layout:
    ``{"name": ..., "base": {...}, "parameter": [{"key": ..., "values": [...]}]}``) into
    ``out``; resumable. ``shard=(i, n)`` runs only members i, i+n, …; join with merge()."""
    if isinstance(spec, os.PathLike):
        spec = os.fspath(spec)
    return SweepResult(_epimech.sweep(spec, os.fspath(out), jobs, shard))


def merge(spec: Any, dirs: Sequence["str | os.PathLike[str]"], out: "str | os.PathLike[str]") -> SweepResult:
    """Joins the shards' folders into ``out`` as one sweep (``sweep.csv`` and pictures)."""
    if isinstance(spec, os.PathLike):
        spec = os.fspath(spec)
    return SweepResult(_epimech.merge(spec, [os.fspath(d) for d in dirs], os.fspath(out)))


def diagnose(
    data: "str | os.PathLike[str]",
    config: Any = None,
    out: "str | os.PathLike[str]" = "out/diagnose",
    **overrides: Any,
) -> Dict[str, Any]:
    """The data loop of ``epimech diagnose``: fit to ``data``, residual analysis,
    candidate effects and model selection (minutes: it runs many simulations). Writes
    ``out/report.md``; returns its figures and ``report_text``. The GIL is released, but
    the loop has no stopping point: Ctrl-C is raised when it has finished."""
    path = os.fspath(data)
    if not os.path.isfile(path):
        raise FileNotFoundError(2, f"data = {path!r}: no such file", path)
    file, pairs = _inputs(config, overrides)
    r = _epimech.diagnose(path, file, pairs, os.fspath(out))
    with open(r["report"], encoding="utf-8") as f:
        r["report_text"] = f.read()
    return r
