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


@pytest.fixture(autouse=True, scope="session")
def sigint_as_a_terminal_sends_it():
    # A suite started in the background of a non-interactive shell inherits SIGINT
    # ignored, and Python then installs no KeyboardInterrupt handler: the Ctrl-C tests
    # would test the shell, not the package. Give Python its default handler back.
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
