"""epimech from Python: the hybrid cell-centre/vertex wound-healing model of Mosaffa et al.

    import epimech
    run = epimech.run(**{"purse_string.eps_w": 3.0})      # the wound protocol
    t, a = run.closure_curve()                         # A(t)/A(t_ab) (protocol.normalisation) after ablation
    run.summary["closure_time_s"], run.to_pandas()     # figures and the time series

Configurations are nested dicts with the keys of ``epimech config`` (``default_config()``).
Every function that takes one accepts ``config`` as None (the embedded default, paper
Table 1), a path to a TOML file, or a (partial) nested dict, and overrides as keyword
arguments: dotted keys through ``**{"purse_string.eps_w": 3.0}``, ``purse_string__eps_w=3.0``, or
a section dict ``purse_string={"eps_w": 3.0}``; list values may be lists, tuples or numpy
arrays. Everything is validated before anything runs: a wrong key or value raises
``ValueError`` naming both, a value of the wrong kind ``TypeError``, a missing file
``FileNotFoundError``; a run that stops raises ``SimulationError`` (with the partial run
as ``.run``), a sweep the CLI would end with an error ``SweepError``. Long calls release
the GIL and honour Ctrl-C (``KeyboardInterrupt``; files written so far are kept, and
``run()``'s exception carries the partial run as ``.run``). ``load_run(dir)`` reads a
run folder written by the CLI, ``run(out=…)`` or a sweep. The measured series
(``data/wing_disc_wound_area.csv``) is built in: ``output.data_file = "embedded"``.
"""

from __future__ import annotations

import os
from typing import Any, Dict

from . import _epimech
from ._config import (
    EMBEDDED,
    config_to_toml,
    default_config,
    inputs,
    parse_assignment,
    resolve_config,
)
from ._epimech import SimulationError, __version__, config_keys, default_toml
from ._run import Run, load_run, read_series, resume, run
from ._session import Session
from ._sweep import SweepError, SweepResult, merge, sweep

__all__ = [
    "EMBEDDED",
    "Run",
    "Session",
    "SimulationError",
    "SweepError",
    "SweepResult",
    "config_keys",
    "config_to_toml",
    "default_config",
    "default_toml",
    "diagnose",
    "load_run",
    "merge",
    "parse_assignment",
    "read_series",
    "resolve_config",
    "resume",
    "run",
    "sweep",
    "__version__",
]


def diagnose(
    data: "str | os.PathLike[str]",
    config: Any = None,
    out: "str | os.PathLike[str]" = "out/diagnose",
    **overrides: Any,
) -> Dict[str, Any]:
    """The data loop of ``epimech diagnose``: fit to ``data`` (a CSV file, or
    ``"embedded"`` for the measured series built in), residual analysis,
    candidate effects and model selection (minutes: it runs many simulations). Writes
    ``out/report.md``; returns its figures and ``report_text``. The GIL is released and
    Ctrl-C stops the loop at its next simulation (``KeyboardInterrupt``)."""
    path = os.fspath(data)
    if path != EMBEDDED and not os.path.isfile(path):
        raise FileNotFoundError(2, f"data = {path!r}: no such file", path)
    file, pairs = inputs(config, overrides)
    r = _epimech.diagnose(path, file, pairs, os.fspath(out))
    with open(r["report"], encoding="utf-8") as f:
        r["report_text"] = f.read()
    return r
