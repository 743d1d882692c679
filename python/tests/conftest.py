"""Small tissues and short protocols so that the whole suite takes seconds."""

import pytest

# 61 cells, 60 s of recoil, 4 min of closure: about 0.2 s a run.
TINY = {
    "tissue": {"rings": 4},
    "protocol": {"recoil_duration": 60.0, "t_end": 300.0},
    "output": {"data_file": ""},
}


@pytest.fixture
def tiny():
    return {k: dict(v) for k, v in TINY.items()}
