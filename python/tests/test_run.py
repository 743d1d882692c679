import os
import pathlib
import signal
import threading
import time

import numpy as np
import pytest

import epimech


def test_small_run_in_memory(tiny):
    r = epimech.run(tiny, snapshot_every=10)
    assert r.completed and r.out is None
    ts = r.timeseries
    n = len(ts["time_s"])
    assert n == r.summary["steps"]  # one row per step, the elastic response at t_ab included
    assert all(len(v) == n for v in ts.values())
    assert ts["wound_area"].dtype == np.float64 and ts["n_remodel"].dtype == np.int64
    pre = ts["phase"] == "precondition"
    # Preconditioning rows keep their own clock, from the start of preconditioning.
    assert pre.any() and (ts["time_s"][pre] > 0).all()
    assert (np.diff(ts["time_s"][pre]) > 0).all()
    t, a = r.closure_curve()
    assert t[0] == 0.0 and a[0] == 1.0 and t[-1] == pytest.approx(300.0)
    assert r.summary["cells"] == 61 and r.summary["ablated_cells"] == 7
    assert r.summary["closure_time_s"] is None and not r.summary["closed"]
    # Snapshots: the first after ablation, every 10th step, and the last.
    snaps = r.snapshots
    assert snaps[0]["time_s"] == 0.0 and snaps[-1]["time_s"] == pytest.approx(300.0)
    s = snaps[-1]
    nb = len(s["bar_tension"])
    assert s["bar_endpoints"].shape == (nb, 2, 2) and s["bar_kind"].shape == (nb,)
    assert set(np.unique(s["bar_kind"])) == {0, 1, 2}
    assert s["centres"].shape[1] == 2 and s["triangles"].shape[1] == 3
    assert len(s["cells"]) == len(s["cell_area_ratio"])
    assert s["wound"].shape[1] == 2
    # The purse string is on at 300 s: the wound edge is the most tense junction.
    edge = s["bar_tension"][s["bar_kind"] == 2].mean()
    inner = s["bar_tension"][s["bar_kind"] == 1].mean()
    assert edge > inner


def test_run_is_deterministic_and_overrides_matter(tiny):
    a = epimech.run(tiny, snapshot_every=0)
    b = epimech.run(tiny, snapshot_every=0)
    assert np.array_equal(a.timeseries["wound_area"], b.timeseries["wound_area"])
    c = epimech.run(tiny, snapshot_every=0, material__eps_w=3.0)
    assert not np.allclose(a.closure_curve()[1][-5:], c.closure_curve()[1][-5:])
    assert c.config["purse_string"]["eps_w"] == 3.0


def test_run_writes_outputs_and_movie(tiny, tmp_path):
    tiny["output"].update(movie_frames=6, movie_width=120, movie_height=100)
    r = epimech.run(tiny, out=tmp_path / "run")
    for f in ["timeseries.csv", "summary.toml", "config.toml", "closure.gif", "wound_area.png"]:
        assert (tmp_path / "run" / f).is_file(), f
    gif = (tmp_path / "run" / "closure.gif").read_bytes()
    assert gif[:6] == b"GIF89a"
    assert int.from_bytes(gif[6:8], "little") == 120 and int.from_bytes(gif[8:10], "little") == 100
    assert r.out == str(tmp_path / "run")
    rows = (tmp_path / "run" / "timeseries.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + len(r.timeseries["time_s"])


def test_to_pandas(tiny):
    pd = pytest.importorskip("pandas")
    df = epimech.run(tiny, snapshot_every=0).to_pandas()
    assert isinstance(df, pd.DataFrame) and "wound_area_rel" in df


def test_a_run_that_stops_raises_simulation_error_with_the_partial_run(tiny):
    # One Newton iteration and no Δt cuts: the first step after ablation cannot converge.
    tiny["solver"] = {"max_iterations": 1, "final_attempt_iterations": 1}
    tiny["protocol"]["max_dt_cuts"] = 0
    with pytest.raises(epimech.SimulationError) as e:
        epimech.run(tiny)
    assert isinstance(e.value, RuntimeError)
    assert "stopped" in str(e.value)
    partial = e.value.run
    # Preconditioning went through; the elastic response to ablation did not.
    assert not partial.completed and len(partial.timeseries["time_s"]) > 0
    assert (partial.timeseries["phase"] == "precondition").all()
    r = epimech.run(tiny, raise_on_stop=False)
    assert not r.completed and r.summary["stop_reason"].startswith("stopped")


def test_bad_arguments_of_run(tiny, tmp_path):
    with pytest.raises(ValueError, match="snapshot_every"):
        epimech.run(tiny, snapshot_every=-1)
    with pytest.raises(TypeError, match="out"):
        epimech.run(tiny, out=3)
    with pytest.raises(FileNotFoundError, match="tissue.centres_file"):
        epimech.run(tiny, **{"tissue.centres_file": str(tmp_path / "none.csv")})
    # An output folder that cannot be created is an OSError naming it.
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OSError, match="file"):
        epimech.run(tiny, out=blocker / "run")


def test_gil_is_released_during_a_run():
    cfg = {"tissue": {"rings": 6}, "output": {"data_file": ""}, "protocol": {"t_end": 600.0}}
    done = threading.Event()
    out = {}

    def work():
        out["run"] = epimech.run(cfg, snapshot_every=0)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    spins = 0
    while not done.is_set():
        spins += 1
    t.join()
    # Holding the GIL for the whole run would leave this thread a few switch intervals.
    assert spins > 10_000, spins
    assert out["run"].completed


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
def test_ctrl_c_interrupts_a_run():
    long = {"tissue": {"rings": 10}, "output": {"data_file": ""}, "protocol": {"t_end": 36000.0}}
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        epimech.run(long, snapshot_every=0)
    timer.join()
    assert time.monotonic() - start < 5.0


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
@pytest.mark.parametrize("build", ["session", "run"])
def test_ctrl_c_while_the_tissue_is_built_stops_the_build(build):
    # 19 441 cells take most of a second to build (seconds on a loaded machine); every
    # stage asks for Ctrl-C: between the stages, once per cell while the reference areas
    # are computed and the boundary is dressed, once per bar and per cell in the element
    # groups, and in the trial ablation's dressing and rebuild (`run`). Unpolled within:
    # the Delaunay triangulation, the hull trimming and the assembler's pattern, each a
    # fraction of the build.
    big = {"tissue": {"rings": 80}, "output": {"data_file": ""}}
    start = time.monotonic()
    epimech.Session(big)
    whole = time.monotonic() - start
    make = (lambda: epimech.Session(big)) if build == "session" else (
        lambda: epimech.run(big, snapshot_every=0)
    )
    timer = threading.Timer(0.2 * whole, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        make()
    timer.join()
    assert time.monotonic() - start < 0.6 * whole, f"the whole build takes {whole:.1f} s"


def test_force_replaces_an_earlier_run(tiny, tmp_path):
    first = epimech.run(tiny, out=tmp_path / "r", snapshot_every=0)
    with pytest.raises(OSError, match="force"):
        epimech.run(tiny, out=tmp_path / "r", snapshot_every=0)
    again = epimech.run(tiny, out=tmp_path / "r", snapshot_every=0, force=True)
    assert np.array_equal(first.timeseries["wound_area"], again.timeseries["wound_area"])
    with pytest.raises(TypeError, match="force"):
        epimech.run(tiny, out=tmp_path / "r", force="yes")


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
def test_ctrl_c_keeps_the_partial_run():
    long = {"tissue": {"rings": 10}, "output": {"data_file": ""}, "protocol": {"t_end": 36000.0}}
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt) as e:
        epimech.run(long, snapshot_every=0)
    timer.join()
    partial = e.value.run
    assert partial.summary["stop_reason"] == "interrupted" and not partial.completed
    assert len(partial.timeseries["time_s"]) == partial.summary["steps"] > 0


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
def test_a_run_stopped_by_ctrl_c_resumes_to_the_uninterrupted_run(tmp_path):
    # The default 331-cell disc: long enough for Ctrl-C to stop it while it steps.
    config = {"output": {"data_file": "", "movie_frames": 4, "movie_width": 64, "movie_height": 64}}
    whole = epimech.run(config, out=tmp_path / "whole", snapshot_every=0)
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt) as e:
        epimech.run(config, out=tmp_path / "stopped", snapshot_every=0)
    timer.join()
    stopped = len(e.value.run.timeseries["time_s"])
    assert 0 < stopped < len(whole.timeseries["time_s"])
    assert (tmp_path / "stopped" / "checkpoint.cbor").is_file()
    resumed = epimech.resume(tmp_path / "stopped", snapshot_every=0)
    assert resumed.completed and resumed.summary["steps"] == whole.summary["steps"]
    assert not (tmp_path / "stopped" / "checkpoint.cbor").exists()
    for k, v in whole.timeseries.items():
        assert np.array_equal(resumed.timeseries[k], v, equal_nan=k != "phase"), k
    for name in ["timeseries.csv", "closure.gif", "wound_area.png", "config.toml"]:
        assert (tmp_path / "stopped" / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name
    with pytest.raises(ValueError, match="has ended"):
        epimech.resume(tmp_path / "stopped")
    with pytest.raises(TypeError, match="out must be a path"):
        epimech.resume(3)


def test_load_run_reads_a_run_folder(tiny, tmp_path):
    made = epimech.run(tiny, out=tmp_path / "r", snapshot_every=0)
    back = epimech.load_run(tmp_path / "r")
    assert back.out == str(tmp_path / "r") and back.config == made.config
    assert back.summary == made.summary
    for k, v in made.timeseries.items():
        w = back.timeseries[k]
        assert w.dtype == v.dtype, k
        # timeseries.csv keeps 10 significant digits.
        assert np.array_equal(w, v) if k == "phase" else np.allclose(w, v, rtol=1e-9, atol=0, equal_nan=True), k
    assert np.allclose(back.closure_curve()[1], made.closure_curve()[1], rtol=1e-9, atol=0)
    with pytest.raises(FileNotFoundError, match="nowhere"):
        epimech.load_run(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="summary.toml"):
        epimech.load_run(tmp_path / "empty")


def test_to_pandas_without_pandas_names_the_extra(tiny, monkeypatch):
    import sys

    r = epimech.run(tiny, snapshot_every=0)
    monkeypatch.setitem(sys.modules, "pandas", None)  # what an install without it gives
    with pytest.raises(ImportError, match=r"python\[pandas\]"):
        r.to_pandas()


def test_the_package_draws_the_measured_curve_from_anywhere(tiny, tmp_path, monkeypatch):
    # The measured series is built in: no path of the build is needed or recorded.
    import warnings

    monkeypatch.chdir(tmp_path)
    tiny["output"] = {"movie": False}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "measured curve not drawn" would fail here
        r = epimech.run(tiny, out="run", snapshot_every=0)
    assert r.config["output"]["data_file"] == epimech.EMBEDDED
    assert "measured" in (tmp_path / "run" / "wound_area.svg").read_text()
    m = epimech.read_series(epimech.EMBEDDED)
    assert len(m["time_s"]) == 21 and m["wound_area_rel"][0] == 1.0
    package = os.path.dirname(epimech.__file__)
    source = str(pathlib.Path(__file__).resolve().parents[2])
    for f in ["summary.toml", "config.toml"]:
        text = (tmp_path / "run" / f).read_text()
        assert 'data_file = "embedded"' in text, f
        assert package not in text and source not in text, f
