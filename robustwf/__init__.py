"""robustwf: closed-loop, uncertainty-aware wind farm control research.

The package follows the synthesis cycle of Doekemeijer, Fleming & van Wingerden (ACC 2019):
a steady-state Gaussian wake surrogate (:mod:`robustwf.solver`), its calibration against
high-fidelity data, online estimation of the ambient state, robust yaw optimisation, and a
ZeroMQ link that speaks SOWFA's super-controller protocol (:mod:`robustwf.link`).
"""

__version__ = "0.1.0"
