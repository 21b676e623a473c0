"""Suite-wide settings and the native libraries' fixtures.

Native kernel libraries (flexarm.native) are off for the suite and for the processes it starts,
so that every test runs the Numba dispatchers it names and none leaves a builder running
behind it; tests/test_native*.py switch them on where they check them (``natively``)."""

import os
import subprocess
import sys

import pytest

os.environ["FLEXARM_NATIVE"] = "0"


@pytest.fixture
def natively(monkeypatch):
    """Native libraries on, this process's records and loaded libraries cleared."""
    from flexarm import native

    monkeypatch.setenv("FLEXARM_NATIVE", "1")
    for state in (native._LOADED, native._MANIFEST_READ, native._RAN_THROUGH_NUMBA):
        state.clear()
    yield
    for state in (native._LOADED, native._MANIFEST_READ, native._RAN_THROUGH_NUMBA):
        state.clear()


@pytest.fixture
def library_calls(monkeypatch):
    """Whether each call that reached a native library was served by it."""
    from flexarm import native

    calls = []
    served = native._Library.__call__

    def counted(self, *args):
        result = served(self, *args)
        calls.append(result is not native.MISSING)
        return result

    monkeypatch.setattr(native._Library, "__call__", counted)
    return calls


HEAVY_MODULES = ("numba", "llvmlite", "scipy", "symengine")


def warm_run(argv: list, timeout: float) -> tuple:
    """``flexarm argv`` in a fresh process with the native libraries on: (its exit status, the
    modules of HEAVY_MODULES it loaded)."""
    probe = ("import sys, io, contextlib\n"
             "from flexarm.cli.main import main\n"
             f"with contextlib.redirect_stdout(io.StringIO()): status = main({argv!r})\n"
             f"print(status, *sorted({{m.split('.')[0] for m in sys.modules}} & {set(HEAVY_MODULES)!r}))\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          env=dict(os.environ, FLEXARM_NATIVE="1"), timeout=timeout)
    assert done.returncode == 0, done.stderr
    status, *loaded = done.stdout.split()
    return int(status), set(loaded)
