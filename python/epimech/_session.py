"""``Session``: a tissue stepped by the caller, with read-only state and tables."""

from __future__ import annotations

import contextlib
import threading
from typing import Any, Dict, Iterator, Optional, Sequence, Tuple

import numpy as np

from . import _args, _epimech
from ._config import inputs
from ._run import warn_unsteady


def _restore(payload: bytes, *earlier: Any) -> "Session":
    """The session pickled as ``payload`` (``Session.__reduce__``)."""
    if earlier or not isinstance(payload, bytes):
        raise ValueError(
            "cannot unpickle this Session: an earlier epimech pickled it as its configuration "
            "and calls; this one pickles the state (rebuild it, or unpickle it with that "
            "version)"
        )
    s = Session.__new__(Session)
    s._lock = threading.Lock()
    s._s = _epimech.Session.from_state(payload)
    s._config = s._s.config()
    return s


class Session:
    """A tissue built from a configuration and stepped by the caller.

        s = epimech.Session(**{"tissue.rings": 6})
        s.precondition(); s.ablate()
        for _ in range(24): s.step(10.0)                 # recoil
        s.purse_string(eps=3.0)                           # ε_w, from now on
        while s.wound_area_rel > 0.05: s.step(10.0, remodel=True)

    ``precondition()`` comes first: ``step()``, ``ablate()`` and ``purse_string()``
    refuse an unrelaxed tissue. The state is read-only properties (arrays are fresh
    copies; lengths in the units of ``tissue.cell_size``, times in s); only ``eps_w`` can
    be set. ``cells()``, ``vertices()``, ``edges()``, ``bonds()``: pandas tables with
    stable ids. ``copy()``, ``copy.copy`` and ``copy.deepcopy`` give an independent
    session in the same state without recomputing it (the tissue is cloned: stepped
    alike, the copy and the original stay equal to the bit). Pickle stores the state
    itself (the tissue's keyed state with its rest lengths and rates, the time, A(t_ab),
    the cell ids, the protocol's counts and the configuration): unpickled, the session
    steps on as the original does, to the bit, whatever calls (or Ctrl-C) made it; a
    damaged pickle, or one of another version, is a ValueError. A step that cannot
    be taken raises ``SimulationError``. One session serves one thread at a time; a call
    while another thread's call runs is a RuntimeError.
    """

    __slots__ = ("_s", "_lock", "_config")

    def __init__(self, config: Any = None, **overrides: Any):
        self._lock = threading.Lock()
        self._s = _epimech.Session(*inputs(config, overrides))
        self._config: Dict[str, Dict[str, Any]] = self._s.config()

    @contextlib.contextmanager
    def _busy(self) -> Iterator[Any]:
        if not self._lock.acquire(blocking=False):
            raise RuntimeError(
                "this Session is in use by another thread: a Session serves one thread at a "
                "time (give each thread its own, e.g. with session.copy())"
            )
        try:
            yield self._s
        finally:
            self._lock.release()

    def _get(self, name: str) -> Any:
        with self._busy() as s:
            return getattr(s, name)

    def _call(self, name: str, *args: Any) -> Any:
        """The Rust session's method ``name``, called while this thread holds it."""
        with self._busy() as s:
            return getattr(s, name)(*args)

    # --- the protocol's pieces -------------------------------------------------------

    def precondition(self) -> Dict[str, Any]:
        """Relax to the homeostatic state as the protocol does; dict of what it took
        (``time_s``, ``steps``, ``converged``, ``strain_deviation``). Not reaching the
        steady state within ``protocol.precondition_max`` is a ``RuntimeWarning``."""
        r = self._call("precondition")
        summary = {
            "precondition_converged": r["converged"],
            "precondition_strain_deviation": r["strain_deviation"],
            "steps": r["steps"],
        }
        warn_unsteady(summary, self._config, stacklevel=3)
        return r

    def ablate(self, centre: Optional[Sequence[float]] = None, radius: Optional[float] = None) -> int:
        """Remove the cells whose centres lie in the circle (default: the ``wound``
        section; ``centre`` exactly two values) and solve the elastic response; returns
        the number of cells removed."""
        c = None if centre is None else _args.pair("centre", centre)
        return self._call("ablate", c, _args.optional_real("radius", radius))

    def step(self, dt: float, remodel: bool = False) -> Dict[str, Any]:
        """Advance by ``dt`` seconds; with ``remodel`` the connectivity follows. Returns
        newton_iterations, residual, substeps, cuts (and closed, changes)."""
        dt = _args.real("dt", dt)
        if not isinstance(remodel, (bool, np.bool_)):
            raise TypeError(f"remodel must be True or False, not {remodel!r}")
        return self._call("step", dt, bool(remodel))

    def advance(self) -> Dict[str, Any]:
        """One step of ``run``'s schedule after ablation, the step the CLI run takes at
        this time: recoil steps up to ``protocol.recoil_duration``, then closure steps
        with the purse string (as ``effects`` ramps and relaxes it) and the topology
        changes. Returns phase, time_s, dt_s, newton_iterations, residual and closed (why
        the run would stop as closed, or None)."""
        return self._call("advance")

    def remodel(self) -> Dict[str, Any]:
        """GDT flips, then intercalation at the wound edge: closed, changes."""
        return self._call("remodel")

    def purse_string(self, on: bool = True, eps: Optional[float] = None) -> None:
        """Switch the purse string on (at ``eps_w``, or ``eps``) or off."""
        if not isinstance(on, (bool, np.bool_)):
            raise TypeError(f"on must be True or False, not {on!r}")
        self._call("purse_string", bool(on), _args.optional_real("eps", eps))

    def set_area_scale(self, scale: float) -> None:
        """Multiply every reference area A₀ by ``scale`` (1 = as built)."""
        self._call("set_area_scale", _args.real("scale", scale))

    @property
    def eps_w(self) -> float:
        """Purse-string contractility ε_w [-]; may be changed between steps."""
        return self._get("eps_w")

    @eps_w.setter
    def eps_w(self, value: float) -> None:
        v = _args.real("eps_w", value)
        with self._busy() as s:
            s.eps_w = v

    # --- read-only state -------------------------------------------------------------

    @property
    def time(self) -> float:
        """Time after ablation [s] (before ablation: since the end of preconditioning)."""
        return self._get("time")

    @property
    def preconditioned(self) -> bool:
        """Whether ``precondition()`` has run."""
        return self._get("preconditioned")

    @property
    def ablated(self) -> bool:
        return self._get("ablated")

    @property
    def wound_area(self) -> float:
        """Wound area A(t) [length²]; 0 before ablation and once closed."""
        return self._get("wound_area")

    @property
    def wound_area_rel(self) -> float:
        """A(t) over the area ``protocol.normalisation`` names [-]: A(t_ab) (the default,
        ``"opened"``) or the ablated cells' own area (``"ablated_cells"``), as the CLI's
        ``wound_area_rel``; NaN before ablation."""
        return self._get("wound_area_rel")

    @property
    def n_remodel(self) -> int:
        """Topology changes so far (GDT flips and wound-edge intercalations)."""
        return self._get("n_remodel")

    @property
    def n_cells(self) -> int:
        return self._get("n_cells")

    @property
    def positions(self) -> np.ndarray:
        """Every position the solver moves, (n_nodes, 2) [length]: the cell centres
        (rows ``0..n_cells``), then the boundary vertices."""
        return self._get("positions")

    @property
    def centres(self) -> np.ndarray:
        """Cell centres, (n_cells, 2) [length], row i = cell ``cell_ids[i]``."""
        return self._get("centres")

    @property
    def cell_ids(self) -> np.ndarray:
        """Stable id of each cell, (n_cells,) int: its index in the tissue as built,
        kept through ablation (the rows of ``centres``/``areas`` shift, the ids do not)."""
        return self._get("cell_ids")

    @property
    def areas(self) -> np.ndarray:
        """Cell areas, (n_cells,) [length²]."""
        return self._get("areas")

    @property
    def tensions(self) -> np.ndarray:
        """Axial force of every bar, (n_bars,) [force]: nodal bars, then vertex bars, as
        ``bar_kind`` and the snapshot's ``bar_endpoints``."""
        return self._get("tensions")

    @property
    def bar_kind(self) -> np.ndarray:
        """Kind of every bar, (n_bars,) int: 0 nodal (centre to centre), 1 vertex
        (junction), 2 wound edge."""
        return self._get("bar_kind")

    @property
    def wound_edge_tension(self) -> float:
        """Mean tension of the wound-edge bars [force]; NaN without a wound."""
        return self._get("wound_edge_tension")

    @property
    def purse_contractility(self) -> Optional[float]:
        """Contractility now on the wound edge [-], or None while the purse string is off."""
        return self._get("purse_contractility")

    def energies(self) -> Tuple[float, float]:
        """(elastic W_E, area W_A) [force·length]."""
        return self._call("energies")

    def snapshot(self) -> Dict[str, Any]:
        """Geometry, bars (endpoints, kind, tension, strain), cells and wound as arrays."""
        return self._call("snapshot")

    def config(self) -> Dict[str, Dict[str, Any]]:
        """The configuration the session was built from (with ``eps_w`` as now)."""
        return self._call("config")

    # --- tables ----------------------------------------------------------------------

    def _table(self, which: str, index: str) -> Any:
        pd = _args.pandas(f"Session.{which}()")
        return pd.DataFrame(self._call("table", which)).set_index(index)

    def cells(self) -> Any:
        """Cells by stable ``id``: ``x``, ``y`` (centre) [length], ``area`` [length²],
        ``area_ratio`` (A/A₀)."""
        return self._table("cells", "id")

    def vertices(self) -> Any:
        """Vertices by ``id``: ``t:a-b-c`` for the vertex of the triangle of cells a < b
        < c, ``b:N`` for boundary vertex N; ``x``, ``y`` [length], ``boundary``."""
        return self._table("vertices", "id")

    def edges(self) -> Any:
        """Junction edges (vertex bars) by ``id`` (``srce|trgt``): ``srce``, ``trgt``
        (vertex ids), ``kind`` (junction, spoke, arc, wound_edge), ``cell`` (the cell an
        arc bounds, -1 otherwise), ``tension`` [force], ``strain`` [-], ``length``."""
        return self._table("edges", "id")

    def bonds(self) -> Any:
        """Nodal bars (centre to centre): ``cell_a`` < ``cell_b`` (cell ids),
        ``tension`` [force], ``strain`` [-], ``length`` [length]."""
        return self._table("bonds", ["cell_a", "cell_b"])

    # --- copies ----------------------------------------------------------------------

    def copy(self) -> "Session":
        """An independent session in this one's state, cloned (not replayed): stepped as
        this one is, it stays equal to it to the bit."""
        c = Session.__new__(Session)
        c._lock = threading.Lock()
        with self._busy() as s:
            c._s = s.copy()
        c._config = self._config
        return c

    def __copy__(self) -> "Session":
        return self.copy()

    def __deepcopy__(self, memo: Dict[int, Any]) -> "Session":
        return self.copy()

    def __reduce__(self) -> Tuple[Any, Tuple[Any, ...]]:
        # The state itself, not the calls: exact after any call, Ctrl-C included.
        with self._busy() as s:
            return _restore, (s.state(),)

    def __repr__(self) -> str:
        with self._busy() as s:
            return repr(s)
