"""The bracketed root finder against SciPy's Brent method and closed-form roots."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from flexarm.errors import ModelError
from flexarm.link.beam import clamped_free_roots, pinned_free_roots, tip_body_roots
from flexarm.link.roots import bracketed_root


def test_roots_with_closed_forms_to_round_off():
    # cos x = x has the Dottie number; x^3 = 2 has 2^(1/3); a 1e-14 bracket tolerance
    # leaves at most 1e-14 + 4 eps |x| of error
    assert bracketed_root(lambda x: math.cos(x) - x, 0.0, 1.0) == pytest.approx(0.7390851332151607, abs=2e-14)
    assert bracketed_root(lambda x: x**3 - 2.0, 0.0, 2.0) == pytest.approx(2.0 ** (1 / 3), abs=2e-14)
    # a root that is very flat on one side (x^9): Illinois alone would stall, the safeguard bisects
    assert bracketed_root(lambda x: (x - 0.3) ** 9 + 1e-3 * (x - 0.3), -1.0, 5.0) == pytest.approx(0.3, abs=2e-14)


def test_beam_roots_equal_scipys_brentq():
    # the three characteristic equations the beams solve, against brentq on the same brackets
    f_cf = lambda b: math.cos(b) * math.cosh(b) + 1.0  # noqa: E731
    ref = [brentq(f_cf, (j - 1) * np.pi + 1e-12, j * np.pi, xtol=1e-15) for j in range(1, 9)]
    assert np.allclose(clamped_free_roots(8), ref, rtol=0, atol=1e-13)
    f_pf = lambda b: math.tan(b) - math.tanh(b)  # noqa: E731
    ref = [brentq(f_pf, j * np.pi + 1e-9, j * np.pi + 0.5 * np.pi - 1e-9, xtol=1e-15) for j in range(1, 9)]
    assert np.allclose(pinned_free_roots(8), ref, rtol=0, atol=1e-12)
    # Blevins' table for a tip mass equal to the beam's mass: first root 1.24792
    assert tip_body_roots(1, 1.0, 0.0)[0] == pytest.approx(1.24792, abs=5e-6)


def test_a_bracket_without_a_sign_change_is_refused():
    with pytest.raises(ModelError, match="no sign change"):
        bracketed_root(lambda x: x * x + 1.0, -1.0, 1.0)
