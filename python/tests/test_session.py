import numpy as np
import pytest

import epimech


def drive(s, cfg, eps_w_at_tc=None):
    """The protocol of `run`, one call at a time; A/A_ab after ablation."""
    p = {"recoil_duration": 60.0, "recoil_dt": 5.0, "closure_dt": 10.0, "t_end": 300.0}
    p.update(cfg.get("protocol", {}))
    s.precondition()
    s.ablate()
    areas = [s.wound_area_rel]
    while s.time < p["t_end"] - 1e-9:
        recoil = s.time + 1e-9 < p["recoil_duration"]
        dt = min(p["recoil_dt"], p["recoil_duration"] - s.time) if recoil else p["closure_dt"]
        # The protocol switches the purse string on for the first step after t_c.
        if not recoil and s.purse_contractility is None:
            if eps_w_at_tc is not None:
                s.eps_w = eps_w_at_tc
            s.purse_string()
        r = s.step(dt, remodel=not recoil)
        areas.append(s.wound_area_rel)
        if not recoil and (r["closed"] or s.wound_area_rel < 0.05):
            break
    return np.array(areas)


def test_stepping_session_reproduces_the_protocol(tiny):
    run = epimech.run(tiny, snapshot_every=0)
    s = epimech.Session(tiny)
    areas = drive(s, tiny)
    _, want = run.closure_curve()
    assert len(areas) == len(want)
    assert np.array_equal(areas, want)
    assert s.n_remodel == run.summary["n_remodel"]


@pytest.mark.parametrize(
    "effects", [{}, {"purse_ramp_time": 90.0, "purse_relax_rate": 2e-3, "area_rate": -1e-4}]
)
def test_advancing_session_is_the_run(tiny, effects):
    # `run` (the CLI's protocol::run) and the session drive one Protocol: the schedule,
    # the purse string and the closure test are the same code, so A(t) is the same to
    # the bit, also where the effects shape the purse string and the areas.
    tiny["effects"] = effects
    run = epimech.run(tiny, snapshot_every=0)
    s = epimech.Session(tiny)
    s.precondition()
    s.ablate()
    areas, times, closed = [s.wound_area_rel], [s.time], None
    while closed is None and s.time < tiny["protocol"]["t_end"] - 1e-9:
        r = s.advance()
        assert r["time_s"] == s.time
        areas.append(s.wound_area_rel)
        times.append(s.time)
        closed = r["closed"]
    t, want = run.closure_curve()
    assert np.array_equal(np.array(areas), want)
    assert np.array_equal(np.array(times), t)
    assert (closed is not None) == run.summary["closed"]
    assert s.n_remodel == run.summary["n_remodel"]
    # Before ablation there is no schedule to follow.
    with pytest.raises(RuntimeError, match="advance"):
        epimech.Session(tiny).advance()


@pytest.mark.parametrize("normalisation", ["opened", "ablated_cells"])
def test_session_reads_the_normalisation_as_the_run_does(tiny, normalisation):
    # `protocol.normalisation` picks the area A(t) is reported against; the session's
    # wound_area_rel must be the CLI run's to the bit under either reading, and closure
    # (which keeps A(t_ab)) must not move.
    tiny["protocol"] = dict(tiny["protocol"], normalisation=normalisation)
    run = epimech.run(tiny, snapshot_every=0)
    s = epimech.Session(tiny)
    s.precondition()
    s.ablate()
    areas, closed = [s.wound_area_rel], None
    while closed is None and s.time < tiny["protocol"]["t_end"] - 1e-9:
        closed = s.advance()["closed"]
        areas.append(s.wound_area_rel)
    _, want = run.closure_curve()
    assert np.array_equal(np.array(areas), want)
    assert s.wound_area_rel == run.timeseries["wound_area_rel"][-1]
    # The session names the area it divides by, as the CLI's progress line does.
    symbol = {"opened": "A(t_ab)", "ablated_cells": "A_cells"}[normalisation]
    assert f"A/{symbol} = {s.wound_area_rel:.4f}" in repr(s)
    # The two readings differ by one factor per run, A(t_ab)/A_cells, which is not 1
    # (the hole opens in the instantaneous response).
    opened = dict(tiny, protocol=dict(tiny["protocol"], normalisation="opened"))
    _, base = epimech.run(opened, snapshot_every=0).closure_curve()
    factor = base[0] / areas[0]
    if normalisation == "opened":
        assert factor == 1.0
    else:
        assert abs(factor - 1.0) > 1e-3
        assert np.allclose(np.array(areas) * factor, base, rtol=1e-12, atol=0.0)


def test_changing_eps_w_between_steps(tiny):
    # Setting ε_w at t_c gives exactly the run configured with it from the start...
    changed = drive(epimech.Session(tiny), tiny, eps_w_at_tc=3.0)
    tiny["material"] = {"eps_w": 3.0}
    configured = drive(epimech.Session(tiny), tiny)
    assert np.array_equal(changed, configured)
    # ...and it matters.
    tiny["material"] = {"eps_w": 2.1}
    default = drive(epimech.Session(tiny), tiny)
    assert not np.allclose(changed[-5:], default[-5:])


def test_session_state_as_arrays(tiny):
    s = epimech.Session(tiny)
    assert not s.ablated and np.isnan(s.wound_area_rel) and s.wound_area == 0.0
    pre = s.precondition()
    assert pre["converged"] and pre["steps"] > 0
    n = s.ablate()
    assert n == 7 and s.ablated and s.wound_area_rel == 1.0
    s.step(5.0)
    assert s.time == 5.0
    c, x = s.centres, s.positions
    assert c.shape == (s.n_cells, 2) and x.shape[0] > c.shape[0]
    assert np.array_equal(x[: s.n_cells], c)
    a = s.areas
    assert a.shape == (s.n_cells,) and (a > 0).all()
    t, k = s.tensions, s.bar_kind
    assert t.shape == k.shape and set(np.unique(k)) == {0, 1, 2}
    snap = s.snapshot()
    assert np.array_equal(snap["bar_tension"], t)
    we, wa = s.energies()
    assert we > 0 and wa >= 0
    before = s.wound_edge_tension
    s.purse_string(eps=3.0)
    assert s.purse_contractility == 3.0 and s.eps_w == 3.0
    s.step(10.0)
    assert s.wound_edge_tension > before
    s.purse_string(on=False)
    assert s.purse_contractility is None
    assert "Session(" in repr(s)


def test_session_errors(tiny):
    with pytest.raises(ValueError, match="tissue.rings"):
        epimech.Session(tissue__rings=1)
    s = epimech.Session(tiny)
    for bad in [float("nan"), -1.0, float("inf")]:
        with pytest.raises(ValueError, match="dt"):
            s.step(bad)
    with pytest.raises(ValueError, match="eps_w"):
        s.eps_w = float("nan")
    with pytest.raises(ValueError, match="radius"):
        s.ablate(radius=-1.0)
    s.precondition()
    with pytest.raises(ValueError, match="wound"):
        s.ablate(centre=(100.0, 0.0), radius=1.5)
    s.ablate()
    with pytest.raises(RuntimeError, match="already"):
        s.ablate()
    with pytest.raises(RuntimeError, match="before"):
        s.precondition()
    with pytest.raises(AttributeError):
        s.no_such_attribute


def test_a_step_that_fails_raises_simulation_error(tiny):
    tiny["solver"] = {"max_iterations": 1, "final_attempt_iterations": 1}
    tiny["protocol"]["max_dt_cuts"] = 0
    s = epimech.Session(tiny)
    s.precondition()
    # The elastic response to ablation needs more than one Newton iteration.
    with pytest.raises(epimech.SimulationError, match="Δt = 0"):
        s.ablate()
    assert s.ablated
