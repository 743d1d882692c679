"""What a new user runs first: the README's Python snippet and the example scripts."""

import importlib.util
import os
import pathlib
import re
import subprocess
import sys

import pytest

import epimech

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "python"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def readme_python_snippet():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 1, "the README has one Python snippet"
    return blocks[0]


def test_the_readme_snippet_runs_as_written(tiny, tmp_path, monkeypatch):
    # Issue 24 item 1: the snippet as written, pandas included (the `[pandas]` extra the
    # README installs), in a fresh folder where "out/run" is a run written before.
    pytest.importorskip("pandas")
    monkeypatch.chdir(tmp_path)
    epimech.run(tiny, out="out/run", snapshot_every=0)
    scope = {}
    exec(compile(readme_python_snippet(), "README.md", "exec"), scope)
    run, df, old = scope["run"], scope["df"], scope["old"]
    assert run.completed and run.config["purse_string"]["eps_w"] == 3.0
    assert len(df) == len(run.timeseries["time_s"]) and "wound_area_rel" in df
    assert old.summary["cells"] == 61


def test_closure_vs_data_reads_set_as_the_cli_does():
    m = load("closure_vs_data")
    o = m.overrides_of(["output.movie=false", "material.eps_w=3", "boundary.outer=free"])
    assert o == {"output.movie": False, "material.eps_w": 3, "boundary.outer": "free"}
    # ...and epimech accepts them (a bool for a bool key, an int for a float key).
    c = epimech.resolve_config(**o)
    assert c["output"]["movie"] is False and c["purse_string"]["eps_w"] == 3.0


def test_closure_vs_data_runs_with_set_from_the_command_line(tmp_path):
    # Issue 24 item 11 as reported: the script itself, `--set output.movie=false` among
    # its arguments (it was a ValueError), run as a user runs it.
    pytest.importorskip("matplotlib")
    out = tmp_path / "run"
    sets = ["output.movie=false", "tissue.rings=4", "protocol.recoil_duration=60", "protocol.t_end=300"]
    args = [sys.executable, str(EXAMPLES / "closure_vs_data.py"), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, capture_output=True, text=True, cwd=tmp_path, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr
    assert (out / "closure_vs_data.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "timeseries.csv").is_file() and not (out / "closure.gif").exists()


def test_the_readme_says_how_long_the_install_takes_and_how_to_watch_it():
    # Issue 24 item 12: the build is minutes of silence under pip's spinner (pip keeps a
    # build's output to itself), so the README gives the time and the way to see cargo's
    # lines; a guard that the section keeps both.
    text = (ROOT / "README.md").read_text()
    install = text[text.index("### From Python") : text.index("```python")]
    assert re.search(r"\d+ to \d+ minutes on two cores", install), install
    assert "pip install -v './python[pandas]'" in install and "Compiling" in install, install
