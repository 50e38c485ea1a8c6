"""The two named wake formulations and their registry.

A wake model bundles a parameter set with the sub-models of one formulation; it holds no
state and no equations of its own beyond wiring the pure functions of
:mod:`robustwf.wake.deficit`, :mod:`~robustwf.wake.deflection` and
:mod:`~robustwf.wake.turbulence` together. The solver calls, for each source turbine:

- :meth:`rotor` -> thrust coefficient and axial induction of the source,
- :meth:`wake` -> its velocity deficit at the target points and the turbulence it adds,
- :meth:`combine_ti` -> the targets' turbine TI after this source.

Differences between the formulations (all deliberate, each from its source):

============================  ==============================  ===============================
item                          ``bastankhah2016`` (paper)       ``floris-gauss`` (FLORIS 4.7)
============================  ==============================  ===============================
thrust coefficient in wake    ``Ct(u) cos^2(gamma)``            ``Ct(u) cos(gamma)``
x0                            ``alpha I + beta(1-sqrt(1-Ct))``  ``4 alpha I + 2 beta (...)``
near wake                     potential core (B&PA Eq. 6.13)  linear width ramp from rotor
lateral offset                ``ad D + bd x``                 ``ad + bd x`` (ad in m)
deflection x0, sigma_0        same as deficit                 with ``Ct cos(gamma)`` inside
added TI                      FLORISSE_M constants, source's  FLORIS constants, ambient TI,
                              rotor TI, x < 15 D, weighted by  x <= 15 D, |dy| < 2 D, weighted
                              rotor fraction within 2 sigma    by fraction with deficit > 0.05
                                                               m/s
TI combination                max (Niayifar & Porte-Agel) or   running max of
                              sum of squares (FLORISSE_M)      ``sqrt(I0^2 + dI^2)`` per point
turbine TI                    one value per rotor              one value per rotor point
============================  ==============================  ===============================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from robustwf.errors import ConfigError
from robustwf.turbine import Turbine, axial_induction, thrust_coefficient
from robustwf.wake import deficit as _deficit
from robustwf.wake import deflection as _deflection
from robustwf.wake.params import WakeParams, parameter_set
from robustwf.wake.turbulence import crespo_hernandez

__all__ = ["WakeModel", "Bastankhah2016", "FlorisGauss", "MODELS", "get_model"]


@dataclass(frozen=True)
class Source:
    """State of the source turbine of one solver step, shaped to broadcast on targets.

    ``ct``, ``ai``, ``yaw`` [-, -, deg] are ``(S, 1, 1)``; ``ti`` [-] is ``(S, 1, Pti)``;
    ``diameter`` [m] and ``hub_height`` [m] are ``(S, 1, 1)``.
    """

    ct: np.ndarray
    ai: np.ndarray
    yaw: np.ndarray
    ti: np.ndarray
    diameter: np.ndarray
    ambient_ti: np.ndarray


class WakeModel(Protocol):
    """What the solver needs of a wake formulation."""

    name: str
    params: WakeParams
    #: number of TI values kept per turbine: 1 (per rotor) or ``None`` (per rotor point)
    ti_points: int | None

    def rotor(self, turbine: Turbine, u: np.ndarray, yaw: np.ndarray, pitch: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]: ...

    def wake(self, src: Source, dx: np.ndarray, dy: np.ndarray, dz: np.ndarray,
             u_initial: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def combine_ti(self, ti: np.ndarray, added: np.ndarray, ambient: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Bastankhah2016:
    """The paper's surrogate: Bastankhah & Porte-Agel (2016) with the potential core, yaw
    deflection, rotor offset ``ad D + bd x``, Katic sum-of-squares combination and
    Crespo-Hernandez added turbulence combined after Niayifar & Porte-Agel (2016).

    Parameters
    ----------
    params
        A :class:`WakeParams` (paper form of alpha, beta) or the name of a set in
        ``PARAMETER_SETS["bastankhah2016"]``: ``"paper"`` (default), ``"florisse_m"``,
        ``"floris_v4"``.
    ti_combination
        ``"max"`` (Niayifar & Porte-Agel 2016, default) or ``"sum-of-squares"`` (FLORISSE_M).
    ti_range
        Added turbulence acts up to this many rotor diameters downstream [-] (15).
    """

    params: WakeParams | str = "paper"
    ti_combination: str = "max"
    ti_range: float = 15.0
    name: str = field(default="bastankhah2016", init=False)
    ti_points: int | None = field(default=1, init=False)

    def __post_init__(self) -> None:
        if isinstance(self.params, str):
            object.__setattr__(self, "params", parameter_set("bastankhah2016", self.params))
        if self.ti_combination not in ("max", "sum-of-squares"):
            raise ConfigError("ti_combination", "'max' or 'sum-of-squares'", self.ti_combination)

    def rotor(self, turbine, u, yaw, pitch):
        """Thrust coefficient ``Ct(u) cos^2(gamma)`` [-] and induction ``(1-sqrt(1-Ct))/2`` [-]."""
        ct = thrust_coefficient(turbine, u, yaw, pitch) * np.cos(np.deg2rad(yaw))
        return ct, 0.5 * (1.0 - np.sqrt(1.0 - ct))

    def wake(self, src, dx, dy, dz, u_initial):
        p = self.params
        d = src.diameter
        k = p.ka * src.ti + p.kb
        x0 = _deficit.near_wake_length_bastankhah2016(d, src.yaw, src.ct, src.ti, p.alpha, p.beta)
        sigma0 = d / (2.0 * np.sqrt(2.0))
        sigma_y0 = sigma0 * np.cos(np.deg2rad(src.yaw))
        beyond = np.maximum(dx - x0, 0.0)
        delta = _deflection.deflection_bastankhah2016(
            dx, x0, src.yaw, src.ct, d, k, sigma_y0 + k * beyond, sigma0 + k * beyond,
            sigma_y0, sigma0, p.ad, p.bd,
        )
        dyc = dy - delta
        deficit, sigma_y, sigma_z = _deficit.deficit_bastankhah2016(
            dx, dyc, dz, x0, src.yaw, src.ct, d, k
        )
        inside = (dyc / sigma_y) ** 2 + (dz / sigma_z) ** 2 <= 4.0
        overlap = np.mean(inside, axis=-1, keepdims=True)
        added = crespo_hernandez(src.ai, src.ti, dx / d, p.ti_constant, p.ti_ai, p.ti_initial,
                                 p.ti_downstream)
        added = overlap * added * (dx < self.ti_range * d)
        return deficit, added

    def combine_ti(self, ti, added, ambient):
        if self.ti_combination == "max":
            return np.maximum(ti, np.sqrt(ambient**2 + added**2))
        return np.sqrt(ti**2 + added**2)


@dataclass(frozen=True)
class FlorisGauss:
    """FLORIS v4.7's ``gauss`` velocity + ``gauss`` deflection + ``crespo_hernandez``
    turbulence + ``sosfs`` combination, with secondary steering, yaw-added recovery and
    transverse velocities (the GCH features) off.

    Parameters
    ----------
    params
        A :class:`WakeParams` (FLORIS form of alpha, beta; ``ad`` in m) or a set name in
        ``PARAMETER_SETS["floris-gauss"]`` (``"floris_v4"``, default).
    """

    params: WakeParams | str = "floris_v4"
    name: str = field(default="floris-gauss", init=False)
    ti_points: int | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        if isinstance(self.params, str):
            object.__setattr__(self, "params", parameter_set("floris-gauss", self.params))

    def rotor(self, turbine, u, yaw, pitch):
        """FLORIS's cosine-loss thrust ``Ct(u) cos(gamma)`` [-] and induction [-]."""
        ct = thrust_coefficient(turbine, u, yaw, pitch)
        return ct, axial_induction(ct, yaw)

    def wake(self, src, dx, dy, dz, u_initial):
        p = self.params
        d = src.diameter
        delta = _deflection.deflection_floris(dx, src.yaw, src.ct, src.ti, d, p.alpha, p.beta,
                                              p.ka, p.kb, p.ad, p.bd)
        deficit = _deficit.deficit_floris(dx, dy - delta, dz, src.yaw, src.ct, src.ti, d,
                                          p.alpha, p.beta, p.ka, p.kb)
        overlap = np.mean(deficit * u_initial > 0.05, axis=-1, keepdims=True)
        dxe = np.where(dx > -0.1, dx, 0.0) + (dx <= 0.1)
        added = crespo_hernandez(src.ai, src.ambient_ti, dxe / d, p.ti_constant, p.ti_ai,
                                 p.ti_initial, p.ti_downstream)
        added = overlap * added * ((dx > 0.0) & (dx <= 15.0 * d)) * (np.abs(dy) < 2.0 * d)
        return deficit, added

    def combine_ti(self, ti, added, ambient):
        return np.maximum(np.sqrt(added**2 + ambient**2), ti)


#: Registry of formulations by name.
MODELS: dict[str, type] = {"bastankhah2016": Bastankhah2016, "floris-gauss": FlorisGauss}


def get_model(model: str | WakeModel | None = None, params: WakeParams | str | None = None
              ) -> WakeModel:
    """A wake model from a name (``"bastankhah2016"`` default, ``"floris-gauss"``) or itself."""
    if model is None:
        model = "bastankhah2016"
    if not isinstance(model, str):
        return model
    if model not in MODELS:
        raise ConfigError("model", f"one of {sorted(MODELS)}", model)
    return MODELS[model]() if params is None else MODELS[model](params=params)
