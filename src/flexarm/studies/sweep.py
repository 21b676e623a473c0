"""Parameter studies: what to vary (arm-file keys, joint angles, run options), the design (a grid
or a Latin hypercube) and the metrics of each point (modal or simulated).

    sweep = make_sweep(arm, ["link[2].tip.mass=0.1:10:log:50", "theta2=0:180deg:37"],
                       ["frequencies", "j_alpha"])
    points = design_points(sweep)              # (N, parameters) DataFrame, index 'point'
    table = evaluate_points(sweep, points)     # one row per point: parameters, metrics, status

Execution over many processes, streaming to Parquet and resuming: :mod:`flexarm.studies.sweep_run`.

A parameter is ``NAME=SPEC``. NAME is ``thetaK`` (joint K's coordinate: the operating point of a
modal analysis, the start of a manoeuvre), a run option of :func:`flexarm.control.plan.plan_run`
(``mu``, ``duration``, ``t_end``, ``bandwidth_hz``, ``zeta``) or any arm-file key as a path:
``link[2].tip.mass``, ``link[*].motor.rotor_inertia`` (every link), ``payload.mass``,
``gravity[2]``; indices count from 1, as the arm file's error messages do. SPEC is
``LOW:HIGH:COUNT`` (evenly spaced), ``LOW:HIGH:log:COUNT`` (geometric), ``V1,V2,...`` or one
value (fixed); in a Latin hypercube ``LOW:HIGH`` or ``LOW:HIGH:log``. A ``deg`` after a number
makes the whole SPEC degrees (``theta2=0:180deg:37``).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from flexarm.arm.spec import ArmSpec, arm_from_document, dump_arm
from flexarm.choices import DESIGNS, MODAL_METRICS, MOTOR_MODELS, RUN_METRICS, SWEEP_METRICS
from flexarm.errors import FlexarmError, ModelError, OptionError

__all__ = ["Parameter", "Sweep", "parse_parameter", "make_sweep", "design_size", "design_values",
           "design_points", "evaluate_points", "evaluate_columns", "metric_columns", "RUN_PARAMETERS"]

RUN_PARAMETERS = ("mu", "duration", "t_end", "bandwidth_hz", "zeta")
"""Sweepable options of :func:`flexarm.control.plan.plan_run` (``mu`` also sets the passivity
margin's mu)."""

_CONFIGURATION = re.compile(r"theta([1-9][0-9]*)$")
_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)(?:\[([1-9][0-9]*|\*)\])?$")
_MAX_POINTS = 10_000_000
DEFAULT_MU = 0.96
"""Damaren's mu (section 5): the passivity margin's default."""
DEFAULT_SETTLING_TOLERANCE = 1e-3
"""The end-effector error (m) under which a run counts as settled."""


@dataclass(frozen=True)
class Parameter:
    """One swept quantity: ``name`` and either its ``values`` (a grid axis, SI units) or the
    range ``low .. high`` (``log``: sampled in log) of a Latin hypercube."""
    name: str
    values: tuple = ()
    low: float = math.nan
    high: float = math.nan
    log: bool = False

    @property
    def kind(self) -> str:
        """'configuration', 'run' or 'arm'."""
        if _CONFIGURATION.match(self.name):
            return "configuration"
        return "run" if self.name in RUN_PARAMETERS else "arm"


def _number(text: str, scale: float, parameter: str) -> float:
    try:
        value = float(text) * scale
    except ValueError:
        raise OptionError("parameters", parameter, f"expected numbers in the SPEC, not {text!r}") from None
    if not math.isfinite(value):
        raise OptionError("parameters", parameter, "expected finite numbers")
    return value


def parse_parameter(text: str) -> Parameter:
    """``NAME=SPEC`` -> :class:`Parameter` (grammar: the module docstring)."""
    if not isinstance(text, str) or text.count("=") != 1:
        raise OptionError("parameters", repr(text), "expected NAME=SPEC, e.g. link[2].tip.mass=0.1:10:log:50")
    name, spec = (part.strip() for part in text.split("="))
    _check_name(name, text)
    scale = math.pi / 180.0 if "deg" in spec else 1.0
    parts = spec.replace("deg", "").split(":")
    if len(parts) == 1:
        values = tuple(_number(v, scale, text) for v in parts[0].split(","))
        return Parameter(name, values=values)
    log = len(parts) >= 3 and parts[2] == "log"
    count_text = parts[3] if log and len(parts) == 4 else parts[2] if len(parts) == 3 and not log else None
    if len(parts) > 4 or (len(parts) == 4 and not log):
        raise OptionError("parameters", text, "expected LOW:HIGH:COUNT, LOW:HIGH:log:COUNT or LOW:HIGH[:log]")
    low, high = _number(parts[0], scale, text), _number(parts[1], scale, text)
    if log and not (low > 0 and high > 0):
        raise OptionError("parameters", text, "expected LOW and HIGH > 0 on a log scale")
    if count_text is None:
        return Parameter(name, low=low, high=high, log=log)
    if not count_text.isdigit() or not 1 <= int(count_text) <= _MAX_POINTS:
        raise OptionError("parameters", text, f"expected a COUNT of points 1..{_MAX_POINTS}, not {count_text!r}")
    count = int(count_text)
    grid = np.geomspace(low, high, count) if log else np.linspace(low, high, count)
    return Parameter(name, values=tuple(float(v) for v in grid), low=low, high=high, log=log)


def _check_name(name: str, text: str) -> None:
    if _CONFIGURATION.match(name) or name in RUN_PARAMETERS:
        return
    if not name or not all(_SEGMENT.match(segment) for segment in name.split(".")):
        raise OptionError("parameters", text, "expected NAME as thetaK, a run option ("
                          + ", ".join(RUN_PARAMETERS) + ") or an arm-file key such as link[2].tip.mass")


@dataclass(frozen=True, eq=False)
class Sweep:
    """A parameter study: the base arm (its TOML document), the parameters, the metrics and
    the fixed options (model, run, design). ``token`` names it (same study, same token)."""
    document: dict
    arm_name: str
    parameters: tuple
    metrics: tuple
    run: dict = field(default_factory=dict)
    motor_model: str = "complete"
    geometric_stiffening: bool = True
    design: str = "grid"
    samples: int = 0
    seed: int = 0
    mu: float = DEFAULT_MU
    settling_tolerance: float = DEFAULT_SETTLING_TOLERANCE
    n_modes: int = 0
    token: str = ""

    @property
    def names(self) -> tuple:
        return tuple(p.name for p in self.parameters)

    @property
    def simulates(self) -> bool:
        return any(m in RUN_METRICS for m in self.metrics)


def make_sweep(arm: ArmSpec, parameters, metrics, run: dict | None = None, design: str = "grid",
               samples: int = 0, seed: int = 0, motor_model: str = "complete",
               geometric_stiffening: bool = True, mu: float = DEFAULT_MU,
               settling_tolerance: float = DEFAULT_SETTLING_TOLERANCE) -> Sweep:
    """A checked :class:`Sweep` of ``arm``.

    Parameters
    ----------
    parameters : sequence of str or Parameter
        ``NAME=SPEC`` (module docstring).
    metrics : sequence of str
        Of ``SWEEP_METRICS``: modal (frequencies, j_alpha, passivity_margin) at each
        configuration, or of a simulated run (peak_tip_deflection, final_error, energy_error,
        settling_time), which needs ``run``.
    run : dict, optional
        Keyword arguments of :func:`flexarm.control.plan.plan_run` (what ``flexarm simulate``
        would plan); a run parameter of the sweep overrides its entry, a configuration parameter
        sets ``start``.
    design, samples, seed : 'grid' (every combination of the parameters' values) or 'lhs' (a
        Latin hypercube of ``samples`` points from ``seed``)
    mu : passivity margin's mu (eq. 11) unless ``mu`` is swept
    settling_tolerance : end-effector error (m) that counts as settled
    """
    params = tuple(p if isinstance(p, Parameter) else parse_parameter(p) for p in parameters)
    if not params:
        raise OptionError("parameters", "none", "expected at least one NAME=SPEC")
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise OptionError("parameters", ", ".join(names), "expected each NAME once")
    metrics = tuple(metrics)
    if not metrics:
        raise OptionError("metrics", "none", f"expected one or more of {', '.join(SWEEP_METRICS)}")
    for metric in metrics:
        if metric not in SWEEP_METRICS:
            raise OptionError("metrics", metric, f"expected one of {', '.join(SWEEP_METRICS)}")
    if design not in DESIGNS:
        raise OptionError("design", design, f"expected one of {', '.join(DESIGNS)}")
    if motor_model not in MOTOR_MODELS:
        raise OptionError("motor_model", motor_model, f"expected one of {', '.join(MOTOR_MODELS)}")
    _check_design(params, design, samples)
    if any(m in RUN_METRICS for m in metrics) and run is None:
        raise OptionError("run", "none", "the run metrics need the manoeuvre to simulate "
                          "(plan_run's keyword arguments)")
    document = tomllib.loads(dump_arm(arm))
    sweep = Sweep(document=document, arm_name=arm.name, parameters=params, metrics=metrics,
                  run=dict(run or {}), motor_model=motor_model,
                  geometric_stiffening=bool(geometric_stiffening), design=design,
                  samples=int(samples), seed=int(seed), mu=float(mu),
                  settling_tolerance=float(settling_tolerance))
    _check_configuration_names(sweep, arm.n_links)
    _check_spatial_parameters(sweep, arm.space)
    base = _build_model(sweep, {p.name: _first(p) for p in params if p.kind == "arm"})
    n_modes = base.nq - base.n_links
    return _with_token(Sweep(**{**sweep.__dict__, "n_modes": n_modes}))


def _first(p: Parameter) -> float:
    return p.values[0] if p.values else p.low


def _check_design(params, design: str, samples: int) -> None:
    if design == "lhs":
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or not 1 <= samples <= _MAX_POINTS:
            raise OptionError("samples", repr(samples), f"expected a number of points 1..{_MAX_POINTS} for a Latin hypercube")
        for p in params:
            if p.values and len(p.values) > 1 and not math.isfinite(p.low):
                raise OptionError("parameters", p.name, "expected LOW:HIGH[:log] in a Latin hypercube, not a list")
        return
    for p in params:
        if not p.values:
            raise OptionError("parameters", p.name, "expected LOW:HIGH:COUNT (a grid needs a COUNT)")
    total = math.prod(len(p.values) for p in params)
    if total > _MAX_POINTS:
        raise OptionError("parameters", " x ".join(str(len(p.values)) for p in params),
                          f"expected at most {_MAX_POINTS} grid points, got {total}")


SPATIAL_MEANINGLESS = {"segments": "a spatial link is one floating frame (no welded segments)"}
"""Arm-file keys a spatial arm does not use, and why (a sweep over them is refused)."""


def _check_spatial_parameters(sweep: Sweep, space: str) -> None:
    """A sweep of a key that a spatial arm ignores or cannot have is an OptionError naming it."""
    if space != "spatial":
        return
    for p in sweep.parameters:
        if p.kind != "arm":
            continue
        words = [_SEGMENT.match(segment).group(1) for segment in p.name.split(".")]
        for word, why in SPATIAL_MEANINGLESS.items():
            if word in (words[0], words[-1]):
                raise OptionError("parameters", p.name, f"expected a key that a spatial arm uses ({why})")


def _check_configuration_names(sweep: Sweep, n_links: int) -> None:
    for p in sweep.parameters:
        match = _CONFIGURATION.match(p.name)
        if match and not 1 <= int(match.group(1)) <= n_links:
            raise OptionError("parameters", p.name, f"expected theta1..theta{n_links} for this arm")


def _with_token(sweep: Sweep) -> Sweep:
    """The sweep with its token: a hash of everything that decides its points and results."""
    text = json.dumps([sweep.document, [p.__dict__ for p in sweep.parameters], sweep.metrics,
                       sweep.run, sweep.motor_model, sweep.geometric_stiffening, sweep.design,
                       sweep.samples, sweep.seed, sweep.mu, sweep.settling_tolerance],
                      sort_keys=True, default=_jsonable)
    return Sweep(**{**sweep.__dict__, "token": hashlib.sha256(text.encode()).hexdigest()[:16]})


def _jsonable(value):
    return value.tolist() if isinstance(value, np.ndarray) else str(value)


# --------------------------------------------------------------------------------------------
# The design
# --------------------------------------------------------------------------------------------
def design_size(sweep: Sweep) -> int:
    """The number of points of the design."""
    return sweep.samples if sweep.design == "lhs" else math.prod(len(p.values) for p in sweep.parameters)


def design_values(sweep: Sweep, index=None) -> dict:
    """The parameter values of the design's points ``index (N,)`` (default: all, 0..N-1): a
    column (N,) per parameter. A grid point comes from its index alone (C order over the
    parameters), so a chunk of points costs only its own size."""
    index = np.arange(design_size(sweep)) if index is None else np.asarray(index, dtype=np.int64)
    if sweep.design == "grid":
        axes = np.unravel_index(index, tuple(len(p.values) for p in sweep.parameters))
        return {p.name: np.asarray(p.values, dtype=float)[axis] for p, axis in zip(sweep.parameters, axes)}
    return {name: column[index] for name, column in _latin_hypercube(sweep).items()}


def design_points(sweep: Sweep):
    """The points of the sweep: a DataFrame (index ``point`` 0..N-1, a column per parameter)."""
    import pandas as pd

    frame = pd.DataFrame(design_values(sweep))
    frame.index.name = "point"
    return frame


@lru_cache(maxsize=4)
def _latin_hypercube(sweep: Sweep) -> dict:
    """One stratum of [0, 1) per point and parameter, strata shuffled independently per
    parameter (McKay et al. 1979), mapped onto each range (in log where asked); kept per sweep,
    so that the chunks of a worker draw it once."""
    rng = np.random.default_rng(sweep.seed)
    n = sweep.samples
    columns = {}
    for p in sweep.parameters:
        if not math.isfinite(p.low):          # a fixed value
            columns[p.name] = np.full(n, p.values[0])
            continue
        u = (rng.permutation(n) + rng.random(n)) / n
        if p.log:
            columns[p.name] = np.exp(np.log(p.low) + u * (np.log(p.high) - np.log(p.low)))
        else:
            columns[p.name] = p.low + u * (p.high - p.low)
    return columns


# --------------------------------------------------------------------------------------------
# Models of the points (built once per process and kept)
# --------------------------------------------------------------------------------------------
_MODELS: dict = {}
_MAX_MODELS = 64


def _set_key(document: dict, path: str, value: float) -> None:
    """``document[path] = value`` for an arm-file key path (1-based indices, ``[*]``: all)."""
    *tables, last = path.split(".")
    targets = [document]
    for segment in tables:
        name, index = _SEGMENT.match(segment).groups()
        targets = [child for target in targets for child in _children(target, name, index, path)]
    name, index = _SEGMENT.match(last).groups()
    for target in targets:
        if index is None:
            target[name] = value
        else:
            vector = target.get(name)
            if not isinstance(vector, list):
                raise OptionError("parameters", path, f"{name} is not a list in this arm")
            for k in _indices(vector, index, path):
                vector[k] = value


def _children(target: dict, name: str, index, path: str) -> list:
    value = target.setdefault(name, {} if index is None else [])
    if index is None:
        if not isinstance(value, dict):
            raise OptionError("parameters", path, f"{name} is not a table in this arm")
        return [value]
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise OptionError("parameters", path, f"{name} is not an array of tables in this arm")
    return [value[k] for k in _indices(value, index, path)]


def _indices(items: list, index: str, path: str) -> range:
    if index == "*":
        return range(len(items))
    k = int(index)
    if k > len(items):
        raise OptionError("parameters", path, f"index {k}: this arm has {len(items)}")
    return range(k - 1, k)


def point_spec(sweep: Sweep, arm_values: dict) -> ArmSpec:
    """The arm of a point: the base document with the arm parameters set (validated)."""
    document = copy.deepcopy(sweep.document)
    for path, value in arm_values.items():
        _set_key(document, path, _integer_if_whole(path, value))
    return arm_from_document(document, f"{sweep.arm_name or 'arm'} at " + ", ".join(
        f"{k}={v:g}" for k, v in arm_values.items()) if arm_values else sweep.arm_name or "arm")


def _integer_if_whole(path: str, value: float):
    """An integer key (modes) takes the whole number: 4.0 -> 4."""
    return int(value) if path.endswith("modes") and float(value).is_integer() else float(value)


def _build_model(sweep: Sweep, arm_values: dict):
    """The planar model of a point's arm, or the spatial one for ``space = 'spatial'``."""
    from flexarm.engine.model import build_model
    from flexarm.engine.spatial_model import build_spatial_model

    spec = point_spec(sweep, arm_values)
    build = build_spatial_model if spec.space == "spatial" else build_model
    return build(spec, sweep.geometric_stiffening, sweep.motor_model)


def _point_model(sweep: Sweep, arm_values: dict) -> tuple:
    """(model, data) of a point's arm, built once per process (the last 64 kept)."""
    from flexarm.engine.model import make_data
    from flexarm.engine.spatial_dynamics import make_spatial_data
    from flexarm.engine.spatial_model import SpatialModel

    key = (sweep.token, tuple(sorted(arm_values.items())))
    if key not in _MODELS:
        if len(_MODELS) >= _MAX_MODELS:
            _MODELS.pop(next(iter(_MODELS)))
        model = _build_model(sweep, arm_values)
        _MODELS[key] = (model, (make_spatial_data if isinstance(model, SpatialModel) else make_data)(model))
    return _MODELS[key]


# --------------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------------
def metric_columns(sweep: Sweep) -> list:
    """The result columns the metrics fill, in order (``status`` and ``message`` follow)."""
    columns = []
    for metric in sweep.metrics:
        if metric == "frequencies":
            columns += [f"f{a + 1}_hz" for a in range(sweep.n_modes)]
        elif metric == "j_alpha":
            columns += [f"j_alpha{a + 1}" for a in range(sweep.n_modes)]
        else:
            columns.append({"peak_tip_deflection": "peak_tip_deflection_m",
                            "final_error": "final_error_m", "energy_error": "energy_error_rms_percent",
                            "settling_time": "settling_time_s"}.get(metric, metric))
    return columns


def evaluate_points(sweep: Sweep, points):
    """Every metric at every row of ``points`` (a slice of :func:`design_points`): a DataFrame
    indexed like ``points`` with the parameters, :func:`metric_columns`, ``status`` ('ok' or
    what went wrong) and ``message`` (:func:`evaluate_columns` as a table)."""
    import pandas as pd

    columns = evaluate_columns(sweep, points.index.to_numpy(),
                               {name: points[name].to_numpy(float) for name in sweep.names})
    return pd.DataFrame(columns).set_index("point")


def evaluate_columns(sweep: Sweep, index, values: dict) -> dict:
    """Every metric at the points ``index (N,)`` whose parameters take ``values`` (a column (N,)
    per parameter name): a dict of arrays (N,), 'point', the parameters, :func:`metric_columns`,
    'status' ('ok' or what went wrong) and 'message'. A point the model cannot answer gets its
    status, NaN metrics, and does not stop the others."""
    n = len(index)
    columns = {"point": np.asarray(index, dtype=np.int64)}
    columns.update({name: np.asarray(values[name], dtype=float) for name in sweep.names})
    columns.update({column: np.full(n, np.nan) for column in metric_columns(sweep)})
    columns["status"] = np.full(n, "ok", dtype=object)
    columns["message"] = np.full(n, "", dtype=object)
    for arm_values, rows in _arm_groups(sweep, columns, n):
        try:
            model, data = _point_model(sweep, arm_values)
        except FlexarmError as error:
            _fail(columns, rows, error)
            continue
        if any(m in MODAL_METRICS for m in sweep.metrics):
            _modal_metrics(sweep, model, data, columns, rows)
        if sweep.simulates:
            for row in rows:
                _run_metrics(sweep, model, columns, row)
    return columns


def _arm_groups(sweep: Sweep, columns: dict, n: int) -> list:
    """(arm parameter values, rows) of each distinct arm of the points, in order of first
    appearance (one model each)."""
    names = [p.name for p in sweep.parameters if p.kind == "arm"]
    if not names or n == 0:
        return [({}, np.arange(n))] if n else []
    keys, first, inverse = np.unique(np.column_stack([columns[name] for name in names]), axis=0,
                                     return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    rows = np.split(np.argsort(inverse, kind="stable"), np.cumsum(np.bincount(inverse))[:-1])
    return [(dict(zip(names, map(float, keys[g]))), rows[g]) for g in np.argsort(first)]


def _fail(columns: dict, rows, error: FlexarmError) -> None:
    columns["status"][rows] = type(error).__name__
    columns["message"][rows] = error.one_line()


def _configurations(sweep: Sweep, model, columns: dict, rows) -> np.ndarray:
    """(B, n) joint coordinates of the points ``rows``: the arm's initial_theta with the swept
    ones set."""
    from flexarm.engine.inputs import joint_angles

    thetas = np.repeat(joint_angles(model, None)[None], len(rows), axis=0)
    for p in sweep.parameters:
        match = _CONFIGURATION.match(p.name)
        if match:
            thetas[:, int(match.group(1)) - 1] = columns[p.name][rows]
    return thetas


def _mus(sweep: Sweep, columns: dict, rows) -> np.ndarray:
    return columns["mu"][rows] if "mu" in sweep.names else np.full(len(rows), sweep.mu)


def _modal_metrics(sweep: Sweep, model, data, columns: dict, rows) -> None:
    """Modal metrics of the points ``rows`` on one model: the compiled batch where it applies
    (no gravity), one :func:`flexarm.linear.modes` per point otherwise."""
    from flexarm.studies.sweep_modal import batch_applies, modal_batch

    thetas = _configurations(sweep, model, columns, rows)
    mus = _mus(sweep, columns, rows)
    m = min(sweep.n_modes, model.nq - model.n_links)
    if batch_applies(model):
        for mu in np.unique(mus):
            at = mus == mu
            batch = modal_batch(model, thetas[at], mu)
            _store_modal(sweep, columns, rows[at], batch.frequencies_hz[:, :m], batch.j_alpha[:, :m],
                         batch.passivity_margin)
            columns["status"][rows[at][~batch.ok]] = "ModelError"
            columns["message"][rows[at][~batch.ok]] = "the mass matrix is not positive definite"
        return
    for k, row in enumerate(rows):
        try:
            f, ja, margin = _one_modal_analysis(model, data, thetas[k], mus[k])
        except FlexarmError as error:
            _fail(columns, [row], error)
            continue
        _store_modal(sweep, columns, [row], f[None, :m], ja[None, :m], np.array([margin]))


def _one_modal_analysis(model, data, theta, mu) -> tuple:
    """Frequencies, J_alpha (:func:`flexarm.linear.modes`; a spatial arm's on its tip position,
    :func:`flexarm.linear.spatial_modes.spatial_modal`) and the eq. 11 margin at one point."""
    from flexarm.engine.spatial_model import SpatialModel
    from flexarm.linear import modes, task_jacobians
    from flexarm.linear.spatial_modes import spatial_modal, spatial_task_jacobians
    from flexarm.linear.transfer import _coefficient_margins

    spatial = isinstance(model, SpatialModel)
    result = spatial_modal(model, theta) if spatial else modes(model, theta, data=data)
    if not result.n_modes:
        raise ModelError("modes: the arm has no vibration modes (rigid links)")
    Jt, Je = (spatial_task_jacobians(model, result.q_bar, "position", data) if spatial else
              task_jacobians(model, result.q_bar))
    n = model.n_links
    b = (Jt @ result.vectors[:n]).T
    e = (Je @ result.vectors[n:]).T
    margin = float(_coefficient_margins(b, e, np.array([mu]))[0].min())
    return result.frequencies_hz, result.j_alpha, margin


def _store_modal(sweep: Sweep, columns: dict, rows, freqs, ja, margin) -> None:
    for a in range(freqs.shape[1]):
        if "frequencies" in sweep.metrics:
            columns[f"f{a + 1}_hz"][rows] = freqs[:, a]
        if "j_alpha" in sweep.metrics:
            columns[f"j_alpha{a + 1}"][rows] = ja[:, a]
    if "passivity_margin" in sweep.metrics:
        columns["passivity_margin"][rows] = margin


def run_metrics(model, plan, result, tolerance: float = DEFAULT_SETTLING_TOLERANCE) -> dict:
    """The run metrics of a simulated manoeuvre: peak tip deflection and energy-balance error
    (as :func:`flexarm.sim.summary.run_summary`), the final end-effector error against the
    rigid arm at the target, and the settling time (after which that error stays below
    ``tolerance``, m; NaN if it never does)."""
    from flexarm.sim.summary import run_summary

    summary = run_summary(model, result)
    q_target = np.zeros(model.nq)
    q_target[: model.n_links] = plan.trajectory(float(result.t[-1]))[0]
    target = _rigid_end_effector(model, q_target)
    error = np.linalg.norm(result.end_effector_xy - target, axis=1)
    outside = np.flatnonzero(error > tolerance)
    settled = (0.0 if outside.size == 0 else float(result.t[outside[-1] + 1])
               if outside[-1] + 1 < result.t.size else math.nan)
    return {"peak_tip_deflection_m": summary["max_tip_deflection_m"],
            "final_error_m": float(error[-1]),
            "energy_error_rms_percent": summary["energy_error_rms_percent"],
            "settling_time_s": settled}


def _rigid_end_effector(model, q: np.ndarray) -> np.ndarray:
    """The end effector's world position (2 or 3 components) at q (nq,) with ``q_e = 0``."""
    from flexarm.engine.kinematics import end_effector
    from flexarm.engine.spatial_dynamics import make_spatial_data, spatial_tip_pose
    from flexarm.engine.spatial_model import SpatialModel

    if isinstance(model, SpatialModel):
        return spatial_tip_pose(model, make_spatial_data(model), q)[0]
    return end_effector(model, q, deflected=False)


def _run_metrics(sweep: Sweep, model, columns: dict, row: int) -> None:
    """Plan and simulate the manoeuvre of the point ``row`` as ``flexarm simulate`` does, then
    its metrics."""
    from flexarm.control.plan import plan_run
    from flexarm.sim.simulate import simulate

    options = dict(sweep.run)
    options.update({name: float(columns[name][row]) for name in sweep.names if name in RUN_PARAMETERS})
    if any(_CONFIGURATION.match(name) for name in sweep.names):
        options["start"] = _configurations(sweep, model, columns, [row])[0]
    try:
        plan = plan_run(model, **options)
        result = simulate(model, plan.trajectory, plan.controller, prescribed=plan.prescribed,
                          **plan.settings)
    except FlexarmError as error:
        _fail(columns, [row], error)
        return
    values = run_metrics(model, plan, result, sweep.settling_tolerance)
    for metric in sweep.metrics:
        if metric in RUN_METRICS:
            column = metric_columns(Sweep(**{**sweep.__dict__, "metrics": (metric,)}))[0]
            columns[column][row] = values[column]
    if result.status != "ok":
        columns["status"][row] = "run"
        columns["message"][row] = str(result.status)
