"""Studies built on the flexarm engine: the Morris & Madani (1995) two-link method.

Modules: :mod:`~flexarm.studies.morris` (rigid closed forms eq. 31-38, per-link state space
eq. 43-55, double impulses), :mod:`~flexarm.studies.workspace` (eq. 39-42, Fig. 3),
:mod:`~flexarm.studies.superposition` (Fig. 8 algorithm, Figs. 9-16, comparison with the
engine), :mod:`~flexarm.studies.double_impulse` (the double impulse on the nonlinear engine).
See docs/morris.md. Parameter studies: :mod:`~flexarm.studies.sweep` (parameters, designs,
metrics), :mod:`~flexarm.studies.sweep_modal` (the compiled modal batch),
:mod:`~flexarm.studies.sweep_run` (Dask, the Parquet store), :mod:`~flexarm.studies.sweep_plot`;
the papers reproduced: :mod:`~flexarm.studies.reproduce` (docs/sweep.md).
"""
