"""FLEXROB's published operation counts (Bascetta et al., section 3) and the matching model.

The paper's figures are for "a two link flexible manipulator without motors", numbers not given;
we take the prototype of its Table 1 (bundled as ``bascetta_prototype``, two clamped-free modes
per link, in a horizontal plane) with the motors removed, no geometric stiffening. :func:`flexrob_model` builds that model,
:func:`flexrob_comparison` counts the generated inverse dynamics and its plain Euler-Lagrange
expansion beside the published numbers.
"""

from __future__ import annotations

import dataclasses

from flexarm.arm.examples import load_example
from flexarm.engine.model import Model, build_model
from flexarm.arm.spec import ArmSpec

__all__ = ["FLEXROB_OPS", "PLAIN_LAGRANGE_OPS_PAPER", "without_motors", "flexrob_model",
           "flexrob_comparison"]

FLEXROB_OPS = {"trig": 2, "add": 484, "mul": 648, "div": 3, "sqrt": None}
"""FLEXROB's model of the two-link, two-mode arm without motors (Maple's cost function; None:
not stated in the paper)."""

PLAIN_LAGRANGE_OPS_PAPER = {"trig": 1899, "add": 1497, "mul": 7418, "div": None, "sqrt": None}
"""The same arm by plain Euler-Lagrange in Maple, as published."""


def without_motors(spec: ArmSpec) -> ArmSpec:
    """The arm with every motor (rotor, gear and stator) removed."""
    return dataclasses.replace(spec, links=tuple(dataclasses.replace(link, motor=None)
                                                 for link in spec.links))


def flexrob_model() -> Model:
    """The model of the paper's count: Bascetta's prototype, no motors, no stiffening, no
    gravity (the bundled file's plane is horizontal)."""
    spec = without_motors(load_example("bascetta_prototype"))
    return build_model(spec, geometric_stiffening=False)


def flexrob_comparison() -> dict:
    """``{'model': text, 'generated': ops, 'plain_lagrange': ops, 'flexrob': ...,
    'plain_lagrange_paper': ...}``
    for the inverse dynamics of :func:`flexrob_model`."""
    from flexarm.codegen.symbolic import derive
    from flexarm.codegen.lagrange_count import lagrange_ops

    model = flexrob_model()
    ops = derive(model, ("inverse_dynamics",)).codes["inverse_dynamics"].ops.as_dict()
    return {"model": "Bascetta prototype, 2 links x 2 modes, no motors, no gravity, no stiffening",
            "generated": ops, "plain_lagrange": lagrange_ops(model).as_dict(),
            "flexrob": dict(FLEXROB_OPS), "plain_lagrange_paper": dict(PLAIN_LAGRANGE_OPS_PAPER)}
