import os
import signal
import threading
import time

import epimech
import numpy as np
import pytest


def spec(values=(1.8, 2.4, 3.0)):
    return {
        "name": "py",
        "base": {
            "tissue": {"rings": 4},
            "protocol": {"recoil_duration": 60.0, "t_end": 120.0},
            "output": {"data_file": ""},
        },
        "parameter": [{"key": "material.eps_w", "values": list(values)}],
    }


def test_sweep_from_a_dict(tmp_path):
    r = epimech.sweep(spec(), out=tmp_path, jobs=2)
    assert len(r) == 3 and r.failed == 0
    assert list(r.table["material.eps_w"]) == [1.8, 2.4, 3.0]
    assert list(r.table["status"]) == ["ok"] * 3
    assert np.isnan(r.table["closure_time_s"]).all()


def test_shards_merge_to_the_whole_sweep(tmp_path):
    whole = epimech.sweep(spec(), out=tmp_path / "whole", jobs=1)
    for i in range(2):
        part = epimech.sweep(spec(), out=tmp_path / f"s{i}", jobs=1, shard=(i, 2))
        assert len(part) == [2, 1][i]
    merged = epimech.merge(spec(), [tmp_path / "s0", tmp_path / "s1"], tmp_path / "merged")
    assert merged.missing == 0
    for col in whole.columns:
        if col != "wall_s":
            a, b = whole.table[col], merged.table[col]
            assert list(a) == list(b) or np.array_equal(a, b, equal_nan=True), col
    with pytest.raises(epimech.SweepError) as e:
        epimech.merge(spec(), [tmp_path / "s0"], tmp_path / "half")
    assert e.value.result.missing == 1


def test_sweep_errors(tmp_path):
    with pytest.raises(ValueError, match="material.epsw"):
        epimech.sweep({"name": "x", "parameter": [{"key": "material.epsw", "values": [1.0]}]}, out=tmp_path)
    with pytest.raises(ValueError, match="shard"):
        epimech.sweep(spec(), out=tmp_path, shard=(2, 2))
    with pytest.raises(FileNotFoundError):
        epimech.sweep(tmp_path / "none.toml", out=tmp_path)
    with pytest.raises(ValueError, match="jobs"):
        epimech.sweep(spec(), out=tmp_path, jobs=0)


def test_diagnose_checks_its_data_first(tmp_path):
    with pytest.raises(FileNotFoundError, match="none.csv"):
        epimech.diagnose(tmp_path / "none.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("time_min,area_percent\n0,100\n0,90\n")
    with pytest.raises(ValueError, match="bad.csv:3"):
        epimech.diagnose(bad, out=tmp_path / "d")


def test_merge_raises_where_the_cli_exits_1_and_counts_missing_apart(tmp_path):
    with pytest.raises(epimech.SweepError) as e:
        epimech.merge(spec(), ["/no/such/dir"], tmp_path / "m")
    r = e.value.result
    assert r.missing == 3 and r.failed == 0 and len(r) == 3
    assert list(r.table["status"]) == ["failed"] * 3  # the table still says so
    part = epimech.sweep(spec(), out=tmp_path / "s0", jobs=1, shard=(0, 2))
    with pytest.raises(epimech.SweepError, match="1 members") as e:
        epimech.merge(spec(), [tmp_path / "s0"], tmp_path / "half")
    assert e.value.result.missing == 1 and e.value.result.failed == 0
    assert part.missing == 0


def test_a_sweep_whose_every_member_fails_raises(tmp_path):
    bad = spec()
    bad["base"]["solver"] = {"max_iterations": 1, "final_attempt_iterations": 1}
    bad["base"]["protocol"]["max_dt_cuts"] = 0
    with pytest.raises(epimech.SweepError, match="every run failed") as e:
        epimech.sweep(bad, out=tmp_path, jobs=1)
    assert e.value.result.failed == 3 and e.value.result.missing == 0


@pytest.mark.parametrize(
    "kwargs, error, name",
    [
        ({"jobs": -1}, ValueError, "jobs"),
        ({"jobs": "2"}, TypeError, "jobs"),
        ({"jobs": 1.5}, TypeError, "jobs"),
        ({"shard": (-1, 2)}, ValueError, "shard"),
        ({"shard": (0, -2)}, ValueError, "shard"),
        ({"shard": 3}, TypeError, "shard"),
    ],
)
def test_sweep_arguments_are_checked_by_name(tmp_path, kwargs, error, name):
    with pytest.raises(error, match=name):
        epimech.sweep(spec(), out=tmp_path, **kwargs)


def test_table_columns_are_numpy_arrays_of_one_type(tmp_path):
    r = epimech.sweep(spec(), out=tmp_path, jobs=2)
    for name, col in r.table.items():
        assert isinstance(col, np.ndarray), name
    assert r.table["status"].dtype.kind == "U" and r.table["dir"].dtype.kind == "U"
    assert r.table["reason"].dtype.kind == "U" and list(r.table["reason"]) == [""] * 3
    assert r.table["material.eps_w"].dtype == np.float64
    assert r.table["index"].dtype == np.int64 and list(r.table["index"]) == [0, 1, 2]
    pd = pytest.importorskip("pandas")
    df = r.to_pandas()
    assert list(df["reason"]) == [""] * 3 and list(df.columns) == r.columns


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
def test_ctrl_c_stops_diagnose_mid_fit(tmp_path):
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        # Minutes of simulations uninterrupted: Ctrl-C must end it within a step or two.
        epimech.diagnose(epimech.EMBEDDED, {"tissue": {"rings": 6}}, out=tmp_path / "d")
    timer.join()
    assert time.monotonic() - start < 10.0
    assert not (tmp_path / "d" / "report.md").exists()


def test_runs_made_elsewhere_are_read_back_not_rerun(tmp_path):
    first = epimech.sweep(spec(), out=tmp_path, jobs=1)
    assert first.ran == 3
    # What another build or machine writes: other absolute paths in [output].
    for summary in tmp_path.glob("*/summary.toml"):
        text = summary.read_text()
        assert 'data_file = ""' in text
        summary.write_text(text.replace('data_file = ""', 'data_file = "/other/build/data/wing_disc_wound_area.csv"'))
    again = epimech.sweep(spec(), out=tmp_path, jobs=1)
    assert again.ran == 0 and list(again.table["status"]) == ["ok"] * 3


CLI = os.environ.get("EPIMECH_CLI")
STUDY = """name = "two_builds"
[base.tissue]
rings = 4
[base.protocol]
recoil_duration = 60.0
t_end = 120.0
[base.output]
movie = false
[[parameter]]
key = "purse_string.eps_w"
values = [1.8, 2.4, 3.0]
"""


@pytest.mark.skipif(not CLI, reason="EPIMECH_CLI names the epimech program (scripts/test sets it after the Rust part)")
def test_the_program_and_the_package_read_each_others_runs(tmp_path):
    # Two builds in two folders, as the portable-build section has them: the
    # program (cargo's target folder) and the installed package (site-packages), with the
    # default measured series (built into each). A shard of each merges, either way; a
    # Python sweep into the program's sweep folder reads its runs back, reruns none.
    import subprocess

    study = tmp_path / "study.toml"
    study.write_text(STUDY)

    def program(*args):
        r = subprocess.run([CLI, "sweep", str(study), *map(str, args)], capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr

    program("--out", tmp_path / "a", "--jobs", 1, "--shard", "0/2")
    epimech.sweep(study, out=tmp_path / "b", jobs=1, shard=(1, 2))
    merged = epimech.merge(study, [tmp_path / "a", tmp_path / "b"], tmp_path / "m")
    assert merged.missing == 0 and merged.failed == 0 and len(merged) == 3
    program("--out", tmp_path / "m2", "--merge", tmp_path / "a", tmp_path / "b")
    program("--out", tmp_path / "whole", "--jobs", 1)
    again = epimech.sweep(study, out=tmp_path / "whole", jobs=1)
    assert again.ran == 0 and list(again.table["status"]) == ["ok"] * 3


@pytest.mark.skipif(os.name != "posix", reason="needs SIGINT")
def test_a_member_stopped_by_ctrl_c_resumes_from_its_checkpoint(tmp_path, capfd):
    # Issue 21 item 4 from Python: Ctrl-C while the second member runs leaves its
    # checkpoint; the same sweep again reads the first back, resumes the second (its
    # progress line says so) and ends with the files of the uninterrupted sweep.
    study = spec(values=(1.8, 2.4))
    study["base"]["tissue"]["rings"] = 8
    study["base"]["protocol"]["t_end"] = 600.0
    whole = epimech.sweep(study, out=tmp_path / "whole", jobs=1)
    second = tmp_path / "stopped" / str(whole.table["dir"][1])
    rows = len((tmp_path / "whole" / second.name / "timeseries.csv").read_text().splitlines())

    def interrupt_two_thirds_through():
        series = second / "timeseries.csv"
        while not (series.is_file() and len(series.read_text().splitlines()) >= 2 * rows // 3):
            time.sleep(0.001)
        os.kill(os.getpid(), signal.SIGINT)

    watch = threading.Thread(target=interrupt_two_thirds_through)
    watch.start()
    with pytest.raises(KeyboardInterrupt):
        epimech.sweep(study, out=tmp_path / "stopped", jobs=1)
    watch.join()
    assert (second / "checkpoint.cbor").is_file()
    capfd.readouterr()
    again = epimech.sweep(study, out=tmp_path / "stopped", jobs=1)
    assert "resumed from its checkpoint" in "".join(capfd.readouterr())
    assert again.failed == 0 and list(again.table["status"]) == ["ok"] * 2
    assert not (second / "checkpoint.cbor").exists()
    for d in whole.table["dir"]:
        a, b = tmp_path / "whole" / str(d), tmp_path / "stopped" / str(d)
        assert (a / "timeseries.csv").read_bytes() == (b / "timeseries.csv").read_bytes(), d
