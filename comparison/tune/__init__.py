"""``canopy tune``: fit :class:`realtime.params.ShadingParams` to path-traced references with optuna.

:mod:`~comparison.tune.spec` (the spec file), :mod:`~comparison.tune.presets` (``--preset``),
:mod:`~comparison.tune.engine` (references and the in-process real-time renders),
:mod:`~comparison.tune.run` (the study, resume, outputs), :mod:`~comparison.tune.report` (the HTML).
"""
