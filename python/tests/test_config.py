import math
import pathlib

import pytest

import epimech


def test_default_config_has_every_key_of_the_cli():
    c = epimech.default_config()
    flat = sorted(f"{s}.{k}" for s, t in c.items() for k in t)
    assert flat == epimech.config_keys()
    assert c["purse_string"]["eps_w"] == 2.1
    assert c["tissue"]["rings"] == 10


def test_round_trip_through_dict_and_toml(tmp_path):
    c = epimech.default_config()
    c["purse_string"]["eps_w"] = 2.7
    c["tissue"]["rings"] = 6
    resolved = epimech.resolve_config(c)
    assert resolved == c
    path = tmp_path / "c.toml"
    path.write_text(epimech.config_to_toml(c))
    assert epimech.resolve_config(path) == c
    assert epimech.resolve_config(str(path)) == c


def test_override_spellings_agree():
    want = epimech.resolve_config({"material": {"eps_w": 3.0}})
    assert epimech.resolve_config(**{"material.eps_w": 3.0}) == want
    assert epimech.resolve_config(material__eps_w=3.0) == want
    assert epimech.resolve_config(material={"eps_w": 3.0}) == want
    # Overrides apply over the config argument, integers are accepted for floats.
    assert epimech.resolve_config({"material": {"eps_w": 1.0}}, material__eps_w=3)["purse_string"]["eps_w"] == 3.0


def test_paths_accept_pathlib(tmp_path):
    data = tmp_path / "a.csv"
    data.write_text("time_min,area_percent\n0,100\n1,120\n2,90\n")
    c = epimech.resolve_config(output__data_file=data)
    assert c["output"]["data_file"] == str(data)


@pytest.mark.parametrize(
    "override, error, words",
    [
        ({"material.eps_w": math.nan}, ValueError, ["purse_string.eps_w", "nan"]),
        ({"material.eps_w": math.inf}, ValueError, ["purse_string.eps_w", "inf"]),
        ({"material.k_v": -1.0}, ValueError, ["material.k_v", "-1"]),
        ({"material.epsw": 1.0}, ValueError, ["material.epsw", "eps_w"]),
        ({"materials.eps_w": 1.0}, ValueError, ["materials.eps_w", "material"]),
        ({"rings": 4}, ValueError, ["rings", "section.field"]),
        ({"tissue.rings": 4.5}, ValueError, ["tissue.rings", "4.5"]),
        ({"tissue.rings": "many"}, ValueError, ["tissue.rings", "many"]),
        ({"tissue.rings": True}, ValueError, ["tissue.rings", "true"]),
        ({"material.k_v": object()}, TypeError, ["material.k_v", "object"]),
        ({"material.k_v": 2**70}, TypeError, ["material.k_v"]),
        ({"wound.radius": 50.0}, ValueError, ["wound"]),
        ({"boundary.outer": "floppy"}, ValueError, ["boundary.outer", "floppy"]),
    ],
)
def test_bad_values_name_the_key_and_value(override, error, words):
    with pytest.raises(error) as e:
        epimech.resolve_config(**override)
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_bad_config_arguments():
    with pytest.raises(TypeError, match="config must be"):
        epimech.resolve_config(42)
    with pytest.raises(TypeError, match="not a string|are strings"):
        epimech.resolve_config({1: 2})
    with pytest.raises(FileNotFoundError) as e:
        epimech.resolve_config("/no/such/config.toml")
    assert "/no/such/config.toml" in str(e.value)


def test_malformed_toml_names_the_file_and_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[material]\nk_v = 2.0\neps_w = \n")
    with pytest.raises(ValueError) as e:
        epimech.resolve_config(p)
    assert "bad.toml" in str(e.value) and "line 3" in str(e.value)


def test_data_files_missing_or_malformed(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        epimech.resolve_config(**{"output.data_file": str(tmp_path / "none.csv")})
    assert "output.data_file" in str(e.value) and "none.csv" in str(e.value)
    bad = tmp_path / "bad.csv"
    bad.write_text("time_min,area_percent\n0,100\n1,abc\n")
    with pytest.raises(ValueError) as e:
        epimech.read_series(bad)
    assert "bad.csv:3" in str(e.value)
    with pytest.raises(ValueError):
        epimech.resolve_config(output__data_file=bad)


def test_read_series(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("time_min,area_percent\n0,100\n1,150\n2,80\n")
    s = epimech.read_series(p)
    assert list(s["time_s"]) == [0.0, 60.0, 120.0]
    assert list(s["wound_area_rel"]) == [1.0, 1.5, 0.8]
    assert s["std"] is None


def test_default_toml_is_the_commented_default():
    text = epimech.default_toml()
    assert "eps_w = 2.1" in text and "#" in text
    assert "movie_frames" in text


def test_numpy_arrays_for_list_valued_keys():
    np = pytest.importorskip("numpy")
    c = epimech.resolve_config(wound__centre=np.array([0.5, 0.0]))
    assert c["wound"]["centre"] == [0.5, 0.0]
    with pytest.raises(ValueError, match="wound.centre"):
        epimech.resolve_config(wound__centre=np.array([0.0, 0.0, 99.0]))


def test_assignments_are_read_as_the_cli_reads_them():
    assert epimech.parse_assignment("output.movie=false") == ("output.movie", False)
    assert epimech.parse_assignment("tissue.rings = 6") == ("tissue.rings", 6)
    assert epimech.parse_assignment("wound.centre=[0.5, 0]") == ("wound.centre", [0.5, 0])
    assert epimech.parse_assignment("boundary.outer=free") == ("boundary.outer", "free")
    with pytest.raises(ValueError, match="key=value"):
        epimech.parse_assignment("output.movie")


def test_the_pandas_extra_is_declared():
    tomllib = pytest.importorskip("tomllib")
    pyproject = pathlib.Path(__file__).parents[1] / "pyproject.toml"
    extras = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]
    assert any(d.startswith("pandas") for d in extras["pandas"])


def test_the_package_is_typed(tmp_path):
    import os
    import subprocess
    import sys

    package = pathlib.Path(epimech.__file__).parent
    assert (package / "py.typed").is_file() and (package / "_epimech.pyi").is_file()
    pytest.importorskip("mypy")
    user = tmp_path / "user.py"
    user.write_text(
        "import epimech\n"
        "s = epimech.Session(tissue__rings=4)\n"
        "t: float = s.time\n"
        "n: str = s.n_cells\n"  # the one error mypy must find: n_cells is an int
    )
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", os.devnull, str(user)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert "missing library stubs" not in r.stdout and "import-untyped" not in r.stdout, r.stdout
    assert "user.py:4: error" in r.stdout and "user.py:3" not in r.stdout, r.stdout
