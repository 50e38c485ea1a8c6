"""The Gaussian wake physics: parameter sets, deficit, deflection, added turbulence and their
combination; the formulations built from them (:mod:`robustwf.wake.formulation`, one module
each in :mod:`robustwf.wake.formulations`, named in :mod:`robustwf.wake.registry`); the models
that pair a formulation with its parameters (:mod:`robustwf.wake.models`), the compiled
kernels specialised per formulation (:mod:`robustwf.wake.kernel`) and their NumPy twin for
one-shot evaluations without numba (:mod:`robustwf.wake.sweep_numpy`,
:mod:`robustwf.wake.vectorised`)."""
