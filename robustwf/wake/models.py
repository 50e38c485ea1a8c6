"""Wake models: a formulation and its parameters, and :func:`get_model`.

A wake model is a frozen bundle of a parameter set and a formulation
(:class:`~robustwf.wake.formulation.Formulation`, from :mod:`robustwf.wake.registry`); it holds
no equations. :class:`FormulationModel` serves every registered formulation;
:class:`Bastankhah2016` and :class:`FlorisGauss` are the named models of the first two shipped
ones (``floris-gch``, FLORIS's Gauss-Curl hybrid, is ``floris-gauss`` with transverse velocities,
secondary steering and yaw-added recovery; :mod:`robustwf.wake.formulations.floris_gch`).

Differences between the formulations (all deliberate, each from its source):

==========================  ================================  ===============================
item                        ``bastankhah2016`` (paper)        ``floris-gauss`` (FLORIS 4.7)
==========================  ================================  ===============================
thrust coefficient in wake  ``Ct(u) cos^2(gamma)``            ``Ct(u) cos(gamma)``
x0                          ``alpha I + beta(1-sqrt(1-Ct))``  ``4 alpha I + 2 beta (...)``
near wake                   potential core (B&PA Eq. 6.13)    linear width ramp from rotor
lateral offset              ``ad D + bd x``                   ``ad + bd x`` (ad in m)
deflection x0, sigma_0      same as deficit                   with ``Ct cos(gamma)`` inside
added TI                    FLORISSE_M constants, source's    FLORIS constants, ambient TI,
                            rotor TI, x < 15 D, weighted by   x <= 15 D, ``|dy| < 2 D``, weighted
                            rotor area inside the 2-sigma     by fraction of rotor points
                            wake circle (continuous)          with deficit > 0.05 m/s
TI combination              max (Niayifar & Porte-Agel) or    running max of
                            sum of squares (FLORISSE_M)       ``sqrt(I0^2 + dI^2)`` per point
turbine TI                  one value per rotor               one value per rotor point
==========================  ================================  ===============================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import replace as _replace
from functools import lru_cache
from typing import Any, Protocol

import numpy as np

from robustwf.wake import formulation as _formulation
from robustwf.wake.formulation import Formulation
from robustwf.wake.params import WakeParams
from robustwf.wake.registry import get_formulation

__all__ = ["WakeModel", "FormulationModel", "Bastankhah2016", "FlorisGauss", "get_model",
           "param_vector"]


class WakeModel(Protocol):
    """What the solver needs of a wake model."""

    name: str
    params: Any
    formulation: Formulation

    def param_vector(self) -> np.ndarray:
        """The parameters in the formulation's order, shape (formulation.n_params,)."""
        ...


def param_vector(params: WakeParams) -> np.ndarray:
    """The parameters in the kernel's order, shape (N,) (the dataclass's field order).

    Parameters
    ----------
    params
        A :class:`WakeParams` or another formulation's parameter dataclass.
    """
    return _formulation.param_vector(params)


@dataclass(frozen=True)
class FormulationModel:
    """A wake model of any registered formulation.

    Parameters
    ----------
    formulation
        The formulation, or its registered name.
    params
        Its parameters (an instance of ``formulation.params_type``), a set name, or ``None``
        for its default set.
    """

    formulation: Formulation | str
    params: Any = None
    name: str = field(default="", init=False)

    def __post_init__(self) -> None:
        if isinstance(self.formulation, str):
            object.__setattr__(self, "formulation", get_formulation(self.formulation))
        object.__setattr__(self, "params", self.formulation.resolve(self.params))
        object.__setattr__(self, "name", self.formulation.name)

    def param_vector(self) -> np.ndarray:
        """The parameters in the formulation's order, shape (formulation.n_params,)."""
        return param_vector(self.params)


@dataclass(frozen=True)
class Bastankhah2016:
    """The paper's surrogate: Bastankhah & Porte-Agel (2016) with the potential core, yaw
    deflection, rotor offset ``ad D + bd x``, Katic sum-of-squares combination and
    Crespo-Hernandez added turbulence combined after Niayifar & Porte-Agel (2016)
    (:mod:`robustwf.wake.formulations.bastankhah2016`).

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
    formulation: Formulation = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        base = get_formulation("bastankhah2016")
        form = base.variant(ti_combination=self.ti_combination)
        if self.ti_range != form.ti_range:
            form = _replace(form, ti_range=self.ti_range)
        object.__setattr__(self, "formulation", form)
        object.__setattr__(self, "params", form.resolve(self.params))

    def param_vector(self) -> np.ndarray:
        """The parameters in the kernel's order, shape (10,)."""
        return param_vector(self.params)


@dataclass(frozen=True)
class FlorisGauss:
    """FLORIS v4.7's ``gauss`` velocity + ``gauss`` deflection + ``crespo_hernandez``
    turbulence + ``sosfs`` combination, with secondary steering, yaw-added recovery and
    transverse velocities (the GCH features) off (:mod:`robustwf.wake.formulations.floris_gauss`).

    Parameters
    ----------
    params
        A :class:`WakeParams` (FLORIS form of alpha, beta; ``ad`` in m) or a set name in
        ``PARAMETER_SETS["floris-gauss"]`` (``"floris_v4"``, default).
    """

    params: WakeParams | str = "floris_v4"
    name: str = field(default="floris-gauss", init=False)
    formulation: Formulation = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "formulation", get_formulation("floris-gauss"))
        object.__setattr__(self, "params", self.formulation.resolve(self.params))

    @property
    def ti_range(self) -> float:
        """Reach of the added turbulence [D] (15, FLORIS's)."""
        return self.formulation.ti_range

    def param_vector(self) -> np.ndarray:
        """The parameters in the kernel's order, shape (10,)."""
        return param_vector(self.params)


#: The named model classes of the shipped formulations; any other registered formulation is
#: served by :class:`FormulationModel`.
_NAMED = {"bastankhah2016": Bastankhah2016, "floris-gauss": FlorisGauss}


def get_model(
    model: "str | WakeModel | None" = None, params: "WakeParams | str | None" = None
) -> WakeModel:
    """A wake model from its name, or the model itself.

    Parameters
    ----------
    model
        A registered formulation's name (:func:`robustwf.wake.registry.names`;
        ``"bastankhah2016"`` for ``None``, the default); a model object is returned as it is.
    params
        A parameter object or a set name for a model given by name; ``None`` is the model's
        default set.
    """
    if model is None:
        model = "bastankhah2016"
    if not isinstance(model, str):
        return model
    if params is None:
        return _default_model(model)
    formulation = get_formulation(model)
    if model in _NAMED:
        return _NAMED[model](params=params)
    return FormulationModel(formulation, params)


@lru_cache(maxsize=None)
def _default_model(name: str) -> WakeModel:
    """The model ``name`` with its default parameters, built once (models are frozen)."""
    formulation = get_formulation(name)
    return _NAMED[name]() if name in _NAMED else FormulationModel(formulation, None)
