"""The example scripts' own logic (their plotting needs matplotlib, not tested here)."""

import importlib.util
import pathlib

import epimech

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "python"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_closure_vs_data_reads_set_as_the_cli_does():
    m = load("closure_vs_data")
    o = m.overrides_of(["output.movie=false", "material.eps_w=3", "boundary.outer=free"])
    assert o == {"output.movie": False, "material.eps_w": 3, "boundary.outer": "free"}
    # ...and epimech accepts them (a bool for a bool key, an int for a float key).
    c = epimech.resolve_config(**o)
    assert c["output"]["movie"] is False and c["purse_string"]["eps_w"] == 3.0
