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
    missing = epimech.merge(spec(), [tmp_path / "s0"], tmp_path / "half")
    assert missing.missing == 1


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
