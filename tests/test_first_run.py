"""Method 'auto' on a fresh install compiles Radau aside (issue 14, first run): a forked
background process fills the disk cache while the run compiles and runs Dormand-Prince, and
a run found stiff waits for it. The compilation itself is replaced here by a short stand-in
that writes a file, so that the test checks the mechanism (fork, wait, no process left
behind) in a second, not Numba's minute of compiling."""

import os
import time

import numpy as np
import pytest

from flexarm.sim import simulate as simulate_module


@pytest.fixture
def stand_in(monkeypatch, tmp_path):
    """Radau 'not compiled', and a compilation that takes 0.3 s and leaves a marker file."""
    marker = tmp_path / "compiled"
    simulate_module.wait_for_radau_aside()   # one started by an earlier run in this process

    def compile_slowly(integrate, method, args, x0, rtol, atol):
        time.sleep(0.3)
        marker.write_text(method)

    monkeypatch.setattr(simulate_module, "is_compiled", lambda module, function: False)
    monkeypatch.setattr(simulate_module, "has_disk_cache", lambda: True)
    monkeypatch.setattr(simulate_module, "_compile_integrator", compile_slowly)
    return marker


def _no_children_left() -> bool:
    try:
        os.waitpid(-1, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")
def test_radau_compiled_aside_is_waited_for_and_leaves_no_process(stand_in):
    started = time.perf_counter()
    assert simulate_module.compile_radau_aside(None, np.zeros(3), 1e-6, np.ones(3))
    # the caller goes on at once: the stand-in's 0.3 s run in the background
    assert time.perf_counter() - started < 0.25 and not stand_in.exists()
    # a second run while the first compiles starts no second compiler
    assert not simulate_module.compile_radau_aside(None, np.zeros(3), 1e-6, np.ones(3))
    simulate_module.wait_for_radau_aside()
    assert stand_in.read_text() == "radau"
    assert _no_children_left()   # the intermediate child was reaped, the compiler was not ours


def test_nothing_is_forked_where_radau_is_compiled(stand_in, monkeypatch):
    monkeypatch.setattr(simulate_module, "is_compiled", lambda module, function: True)
    assert not simulate_module.compile_radau_aside(None, np.zeros(3), 1e-6, np.ones(3))
    simulate_module.wait_for_radau_aside()      # returns at once: nothing to wait for
    assert not stand_in.exists()


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")
def test_post_processing_compiled_aside_is_waited_for(monkeypatch, tmp_path):
    """The post-processing is compiled by a forked process on this run's two-row stand-in
    while the run integrates; the run waits for it before its own post-processing."""
    marker = tmp_path / "post-processed"
    simulate_module.wait_for_post_processing_aside()

    def torques_slowly(t, x, args, n):
        time.sleep(0.3)
        marker.write_text(f"{t.size} rows, {n} links")
        return np.zeros((t.size, n))

    monkeypatch.setattr(simulate_module, "is_compiled", lambda module, function: False)
    monkeypatch.setattr(simulate_module, "has_disk_cache", lambda: True)
    monkeypatch.setattr(simulate_module, "_torques", torques_slowly)
    monkeypatch.setattr(simulate_module, "_result", lambda *args: None)
    model = type("Model", (), {"n_links": 2})()
    started = time.perf_counter()
    assert simulate_module.compile_post_processing_aside(model, None, np.zeros(3))
    assert time.perf_counter() - started < 0.25 and not marker.exists()
    assert not simulate_module.compile_post_processing_aside(model, None, np.zeros(3))
    simulate_module.wait_for_post_processing_aside()
    assert marker.read_text() == "2 rows, 2 links"
    assert _no_children_left()
