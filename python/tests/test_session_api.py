"""The Session behaves like a Python object: read-only state, arguments checked by name,
the protocol's order enforced, copies, tables with stable ids, clear messages."""

import copy
import os
import pickle
import re
import signal
import threading

import numpy as np
import pytest

import epimech

STATE = [
    "time", "ablated", "preconditioned", "wound_area", "wound_area_rel", "n_remodel",
    "n_cells", "positions", "centres", "cell_ids", "areas", "tensions", "bar_kind",
    "wound_edge_tension", "purse_contractility",
]


@pytest.fixture
def ready(tiny):
    s = epimech.Session(tiny)
    s.precondition()
    return s


def test_state_is_read_only_and_unknown_attributes_are_errors(ready):
    ready.ablate()
    ready.step(5.0)
    for name in STATE:
        with pytest.raises(AttributeError):
            setattr(ready, name, 100)
    with pytest.raises(AttributeError):
        ready.eps_V = 2  # a typo of eps_w (or of a config key) is not a new attribute
    ready.step(5.0)
    assert ready.time == 10.0
    with pytest.raises(AttributeError):
        ready.no_such_attribute


def test_state_is_listed_by_dir_and_help(ready):
    listed = dir(ready)
    for name in STATE + ["eps_w", "cells", "vertices", "edges", "bonds", "copy"]:
        assert name in listed, name
    doc = epimech.Session.positions.__doc__
    assert "(n_nodes, 2)" in doc and "length" in doc
    assert "(n_cells,)" in epimech.Session.areas.__doc__


@pytest.mark.parametrize(
    "call, error, name",
    [
        (lambda s: s.step("5"), TypeError, "dt"),
        (lambda s: s.step(None), TypeError, "dt"),
        (lambda s: s.step(True), TypeError, "dt"),
        (lambda s: s.step(5.0, remodel="yes"), TypeError, "remodel"),
        (lambda s: setattr(s, "eps_w", "x"), TypeError, "eps_w"),
        (lambda s: s.ablate(centre=0.0), TypeError, "centre"),
        (lambda s: s.ablate(centre=(0, 0, 99)), ValueError, "centre"),
        (lambda s: s.ablate(centre=("a", 0)), TypeError, "centre[0]"),
        (lambda s: s.ablate(radius="big"), TypeError, "radius"),
        (lambda s: s.purse_string(eps="3"), TypeError, "eps"),
        (lambda s: s.set_area_scale(None), TypeError, "scale"),
    ],
)
def test_arguments_are_checked_by_name(ready, call, error, name):
    with pytest.raises(error, match=name.replace("[", r"\[")):
        call(ready)
    assert not ready.ablated  # nothing happened


def test_numpy_values_are_accepted(ready):
    assert ready.ablate(centre=np.array([0.0, 0.0]), radius=np.float64(1.5)) == 7
    ready.step(np.float32(5.0))
    assert ready.time == 5.0


def test_the_protocol_order_is_enforced(tiny):
    s = epimech.Session(tiny)
    for call in (lambda: s.step(5.0), lambda: s.ablate(), lambda: s.purse_string()):
        with pytest.raises(RuntimeError, match="precondition"):
            call()
    assert not s.preconditioned and s.time == 0.0
    s.precondition()
    assert s.preconditioned and s.ablate() == 7


def test_an_unsteady_preconditioning_warns(tiny):
    tiny["protocol"]["precondition_max"] = 200.0  # two steps: far from the steady state
    s = epimech.Session(tiny)
    with pytest.warns(RuntimeWarning, match="precondition_max"):
        r = s.precondition()
    assert not r["converged"]
    with pytest.warns(RuntimeWarning, match="precondition_max"):
        epimech.run(tiny, snapshot_every=0)


def test_a_tissue_that_cannot_relax_warns_after_the_whole_preconditioning(tiny):
    # Issue 24 item 7 as reported: `material.gamma_v = 0` (the junctions never remodel,
    # so the strains never settle) ran the whole preconditioning and carried on silently.
    tiny["material"] = {"gamma_v": 0.0}
    s = epimech.Session(tiny)
    with pytest.warns(RuntimeWarning, match="did not reach a steady state"):
        r = s.precondition()
    assert not r["converged"] and r["time_s"] == s.config()["protocol"]["precondition_max"]
    assert s.preconditioned  # a warning, not a refusal: the tissue may still be wounded
    assert s.ablate() == 7


def state(s):
    """Everything a session shows of its tissue, as bytes where it is an array."""
    arrays = [s.positions, s.centres, s.cell_ids, s.areas, s.tensions, s.bar_kind]
    scalars = (s.time, s.ablated, s.wound_area, s.wound_area_rel, s.n_remodel, s.n_cells,
               s.eps_w, s.purse_contractility, s.energies())
    return [a.tobytes() for a in arrays], repr(scalars)


def test_copy_and_pickle_branch_one_preconditioned_tissue(ready):
    ready.ablate()
    ready.step(5.0)
    ready.eps_w = 3.0
    branches = [ready.copy(), copy.copy(ready), copy.deepcopy(ready), pickle.loads(pickle.dumps(ready))]
    for b in branches:
        assert b is not ready and state(b) == state(ready)
    # Independent: stepping a branch leaves the original and the other branches as they
    # were...
    before = state(ready)
    branches[0].purse_string()
    for _ in range(6):
        branches[0].step(10.0, remodel=True)
    assert state(ready) == before and state(branches[1]) == before
    # ...and the same calls give the same states to the bit, for the clones and for the
    # replayed pickle alike.
    for s in [ready] + branches[1:]:
        s.purse_string()
        for _ in range(6):
            s.step(10.0, remodel=True)
        assert state(s) == state(branches[0])
    # A copy of a copy after the schedule's own steps, and a pickle of it.
    twig = copy.deepcopy(branches[0])
    for s in (branches[0], twig):
        for _ in range(3):
            s.advance()
    assert state(twig) == state(branches[0])
    assert state(pickle.loads(pickle.dumps(twig))) == state(twig)


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
def test_a_copy_is_the_state_not_a_replay_of_the_calls(tiny):
    # Ctrl-C stops a preconditioning part way (a slow relaxation that never settles): the
    # tissue is left partly relaxed and not marked preconditioned, a state no replay of
    # the session's calls reproduces; the copies and the pickles have it.
    tiny["tissue"]["rings"] = 10
    tiny["material"] = {"gamma_v": 1e-6}
    tiny["protocol"]["precondition_max"] = 1e8  # 10⁶ steps, the most allowed
    s = epimech.Session(tiny)
    built = state(s)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        s.precondition()
    timer.join()
    # The lattice keeps its positions; the rest lengths, and so the tensions, relaxed.
    assert not s.preconditioned and state(s) != built
    copies = [s.copy(), copy.copy(s), copy.deepcopy(s), pickle.loads(pickle.dumps(s))]
    copies.append(pickle.loads(pickle.dumps(copies[0])))
    for c in copies:
        assert state(c) == state(s) and not c.preconditioned


def test_a_pickle_is_the_state_and_steps_on_as_the_original(tiny):
    # The closure phase past topology changes, with ε_w and A₀ changed by hand: the
    # pickle holds the state (rest lengths, rates, far field, ids, counts), so that it
    # steps on as the original to the bit, under the schedule and under the caller's steps.
    tiny["protocol"]["t_end"] = 400.0
    s = epimech.Session(tiny)
    s.precondition()
    s.ablate()
    s.set_area_scale(1.01)
    s.purse_string(eps=6.0)  # a strong purse string: the wound edge intercalates early
    while s.n_remodel == 0 and s.time < 300.0:
        s.step(10.0, remodel=True)
    assert s.n_remodel > 0
    s.eps_w = 5.5
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        p = pickle.loads(pickle.dumps(s, protocol=protocol))
        assert state(p) == state(s) and p.config() == s.config()
    p = pickle.loads(pickle.dumps(s))
    for a, b in ((s, p), (p, s)):  # stepped in either order: nothing shared
        for _ in range(4):
            a.advance()
        a.step(7.0, remodel=True)
    assert state(p) == state(s)
    # An unpickled session pickles again, and stops where the schedule stops.
    q = pickle.loads(pickle.dumps(p))
    while s.time < 400.0 - 1e-9:
        assert s.advance() == q.advance()
    assert state(q) == state(s)
    with pytest.raises(RuntimeError, match="t_end"):
        q.advance()


def test_a_pickle_of_a_session_whose_call_raised_is_its_state(tiny):
    # Newton with one iteration and no cut of Δt: the instantaneous response to the
    # ablation cannot converge, and the cells are gone all the same; the pickle has them
    # gone (it stores the state, not the calls).
    tiny["solver"] = {"max_iterations": 1, "final_attempt_iterations": 1}
    tiny["protocol"]["max_dt_cuts"] = 0
    s = epimech.Session(tiny)
    s.precondition()
    cells = s.n_cells
    with pytest.raises(epimech.SimulationError, match="instantaneous"):
        s.ablate()
    assert s.ablated and s.n_cells < cells
    p = pickle.loads(pickle.dumps(s))
    assert state(p) == state(s) and p.ablated


def fnv1a64(data):
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def sealed(body):
    """A payload as the session writes one: the body, then its digest."""
    return bytes(body) + fnv1a64(body).to_bytes(8, "little")


def test_a_damaged_pickle_is_a_clear_error(ready):
    ready.ablate()
    restore, (payload,) = ready.__reduce__()
    assert state(restore(payload)) == state(ready)
    body = bytearray(payload[:-8])
    flipped = bytearray(payload)
    flipped[len(payload) // 2] ^= 0x10
    cases = [
        (b"", "too short"),
        (payload[:-1], "digest"),
        (payload[: len(payload) // 2], "digest"),
        (bytes(flipped), "digest"),
        (sealed(b"not a session"), "does not decode"),
        # A CBOR map {"format": 1, "version": "0.0.0"}: another version's payload.
        (sealed(b"\xa2\x66format\x01\x67version\x650.0.0"), "epimech 0.0.0"),
        (sealed(body.replace(b"rings = 4", b"rings = 0")), "configuration is not valid"),
        (sealed(body.replace(b"triangles", b"triangleZ")), "does not decode"),
    ]
    for bad, why in cases:
        with pytest.raises(ValueError, match=f"cannot unpickle this Session: .*{why}"):
            restore(bad)
        with pytest.raises(ValueError, match=why):
            pickle.loads(_pickled(restore, bad))
    # A pickle of session 8's layout: (configuration, calls).
    with pytest.raises(ValueError, match="earlier epimech"):
        pickle.loads(_pickled(restore, ready.config(), [("precondition", (), None)]))


def _pickled(restore, *args):
    """A pickle that calls ``restore(*args)``, as ``pickle.dumps(session)`` is."""

    class Carrier:
        def __reduce__(self):
            return restore, args

    return pickle.dumps(Carrier())


def test_a_payload_damaged_anywhere_is_refused_or_rebuilt_never_a_panic(tiny):
    # Every 37th byte of the state changed, the digest recomputed so that the decoder and
    # the rebuild see the damage: each is a ValueError naming what is wrong, or (a
    # changed float) a session; never a panic (a SimulationError "a bug", or a crash).
    tiny["tissue"]["rings"] = 2
    s = epimech.Session(tiny)
    s.precondition()
    s.ablate(radius=0.5)
    restore, (payload,) = s.__reduce__()
    body = payload[:-8]
    refused = rebuilt = 0
    for i in range(0, len(body), 37):
        bad = bytearray(body)
        bad[i] ^= 0xFF
        try:
            restore(sealed(bad))
            rebuilt += 1
        except ValueError as e:
            assert str(e).startswith("cannot unpickle this Session: "), e
            refused += 1
    assert refused > 0 and rebuilt > 0, (refused, rebuilt)


def test_tables_have_stable_ids_and_connectivity(ready):
    pd = pytest.importorskip("pandas")
    before = ready.cells()
    assert isinstance(before, pd.DataFrame) and list(before.index) == list(range(ready.n_cells))
    ready.ablate()
    after = ready.cells()
    # The 7 centre cells are gone; every other cell keeps its id (and its centre, since
    # the ablation itself moves nothing before the elastic response... so compare ids).
    assert len(after) == len(before) - 7
    assert set(after.index) < set(before.index)
    assert list(after.index) == list(ready.cell_ids)
    far = before.index[np.hypot(before.x, before.y) > 3.0]
    assert set(far) <= set(after.index)
    v, e, b = ready.vertices(), ready.edges(), ready.bonds()
    assert v.index.is_unique and e.index.is_unique
    # Connectivity: every edge joins two known vertices; every bond two surviving cells.
    assert set(e.srce) | set(e.trgt) <= set(v.index)
    cells = set(after.index)
    assert set(b.index.get_level_values(0)) | set(b.index.get_level_values(1)) <= cells
    # A triangle's vertex names three surviving cells.
    tri = [i for i in v.index if i.startswith("t:")]
    assert tri and all({int(c) for c in i[2:].split("-")} <= cells for i in tri)
    assert (e.kind == "wound_edge").sum() > 0 and set(e.cell[e.kind == "wound_edge"]) <= cells
    # The tables agree with the arrays.
    assert np.allclose(np.sort(e.tension.to_numpy()), np.sort(ready.tensions[ready.bar_kind != 0]))


def test_messages_are_short_and_say_what_happened(ready, tiny):
    ready.ablate()
    # A step of 1e300 s: under the per-length law the Maxwell bars flow freely and the step
    # may converge; whether it fails or not, no time is printed as a 300-digit integer.
    try:
        ready.step(1e300)
        msg = repr(ready)
        assert "1e300" in msg, msg
    except epimech.SimulationError as e:
        msg = str(e)
        assert re.search(r"dt = [0-9.]+e29\d s", msg), msg
    assert not re.search(r"\d{20}", msg), msg
    tiny["solver"] = {"max_iterations": 1, "final_attempt_iterations": 1}
    tiny["protocol"]["max_dt_cuts"] = 0
    with pytest.raises(epimech.SimulationError) as e:
        epimech.run(tiny)
    assert str(e.value).count("stopped") == 1, str(e.value)


def test_one_session_from_two_threads_is_a_clear_error(tiny):
    tiny["tissue"]["rings"] = 8
    s = epimech.Session(tiny)
    errors = []
    started = threading.Event()

    def other():
        started.set()
        s.precondition()

    t = threading.Thread(target=other)
    t.start()
    started.wait()
    # Keep asking while the other thread preconditions (it takes a while at 8 rings).
    while t.is_alive():
        try:
            s.time
        except RuntimeError as e:
            errors.append(str(e))
            break
    t.join()
    assert errors, "the precondition() finished before a second call could collide"
    assert "another thread" in errors[0] and "Already borrowed" not in errors[0]
