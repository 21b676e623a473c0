"""Linearisation, modes, Damaren's endpoint-node measure, transfer matrix and passivity (issue #5)."""

# Public API
# ----------
# - :func:`linearize` -> :class:`LinearModel` (A, B, C, D with state/input/output names, M, K_t, D);
# - :func:`static_equilibrium`, :func:`stiffness_matrix`, :func:`damping_matrix`;
# - :func:`modes` -> :class:`ModalResult` (unconstrained / constrained modes, physical shapes, J_alpha),
#   :func:`plot_mode_shapes` (Damaren Fig. 6);
# - :func:`endpoint_node_measure` (Damaren eq. 33), :func:`lemma1_residual` (Lemma 1),
#   :func:`jalpha_sweep` (Damaren Figs. 2-5, vectorised), :func:`damaren_arm`;
# - :func:`transfer_matrix` -> :class:`DamarenTransfer` (eq. 10-12), :func:`positive_real`,
#   :func:`mu_threshold`;
# - :func:`bode`, :func:`plot_bode`; :func:`to_control`, :func:`save_npz`, :func:`load_npz`,
#   :func:`save_mat`.
#
# - spatial arms (imported from their modules, so that `import flexarm.linear` stays light):
#   spatial_modes (:func:`spatial_modal` -> ModalResult with 3-D shapes, J_alpha on a task of
#   end-effector rows, :func:`plot_spatial_mode_shapes`), spatial_state_space
#   (:func:`spatial_linearize` -> LinearModel, :func:`spatial_transfer_matrix`).
#
# Modules: state_space (operating point, K_t, D, outputs, linearize), modal (modes), endpoint
# (task Jacobians, J_alpha, Lemma 1, sweeps), transfer (G(s), positive realness, Bode), export
# (python-control, .npz, .mat), _common (shared private helpers).

from __future__ import annotations

from importlib import import_module

# each public name and the module it lives in, imported on first use (PEP 562): planning a run
# needs the modes and the statics, not the transfer matrix, the sweeps or the exporters
_HOMES = {
    "endpoint": ("SWEEP_PARAMETERS", "JAlphaSweep", "_rigid_jacobians", "damaren_arm",
                 "endpoint_node_measure", "jalpha_sweep", "lemma1_residual", "task_jacobians"),
    "export": ("MissingDependencyError", "load_npz", "save_mat", "save_npz", "to_control"),
    "modal": ("JOINTS", "ModalResult", "modal_summary", "modes", "plot_mode_shapes"),
    "state_space": ("EQUILIBRIA", "OUTPUTS", "LinearModel", "damping_matrix", "linearize",
                    "operating_point", "static_equilibrium", "stiffness_matrix"),
    "transfer": ("BodeData", "DamarenTransfer", "PositiveRealResult", "bode", "mu_threshold",
                 "plot_bode", "positive_real", "transfer_matrix"),
}
_MODULE_OF = {name: module for module, names in _HOMES.items() for name in names}


def __getattr__(name: str):
    """A public name of the package, from its module (imported now, then kept here)."""
    if name not in _MODULE_OF:
        raise AttributeError(f"module 'flexarm.linear' has no attribute {name!r}")
    value = getattr(import_module(f"flexarm.linear.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


__all__ = [
    "OUTPUTS",
    "MissingDependencyError",
    "LinearModel",
    "ModalResult",
    "modal_summary",
    "DamarenTransfer",
    "PositiveRealResult",
    "BodeData",
    "JAlphaSweep",
    "operating_point",
    "static_equilibrium",
    "stiffness_matrix",
    "damping_matrix",
    "linearize",
    "modes",
    "plot_mode_shapes",
    "task_jacobians",
    "endpoint_node_measure",
    "lemma1_residual",
    "damaren_arm",
    "jalpha_sweep",
    "transfer_matrix",
    "positive_real",
    "mu_threshold",
    "bode",
    "plot_bode",
    "to_control",
    "save_npz",
    "load_npz",
    "save_mat",
]
