"""Wake model parameters: frozen, validated dataclasses and the named literature sets.

The meaning of ``alpha`` and ``beta`` depends on the formulation, exactly as in the sources:

- ``bastankhah2016`` (the paper's equation for x0): ``... / (alpha*I + beta*(1 - sqrt(1-Ct)))``;
- ``floris-gauss`` (FLORIS v4.7 code): ``... / (4*alpha*I + 2*beta*(1 - sqrt(1-Ct)))``.

So FLORIS's defaults alpha = 0.58, beta = 0.077 are the paper-form 2.32 and 0.154 (FLORISSE_M's
defaults). ``ad`` and ``bd`` are the rotor-induced lateral offset ``ad*D + bd*x`` of the paper
(``ad`` in rotor diameters) for ``bastankhah2016``, and FLORIS's ``ad + bd*x`` (``ad`` in m) for
``floris-gauss``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Iterator, Mapping

import numpy as np

from robustwf.errors import ConfigError

__all__ = [
    "WakeParams",
    "PARAMETER_SETS",
    "PAPER_BOUNDS",
    "CRESPO_HERNANDEZ_FLORIS",
    "parameter_set",
]


@dataclass(frozen=True)
class WakeParams:
    """Parameters Psi of the Gaussian wake model and of the added-turbulence model.

    Parameters
    ----------
    alpha, beta
        Near-wake length coefficients [-] (see the module docstring for their form).
    ka, kb
        Wake expansion ``k = ka*I + kb`` [-].
    ad, bd
        Rotor-induced lateral wake offset: ``ad`` [-] (D, bastankhah2016) or [m]
        (floris-gauss), ``bd`` [-] per metre downstream.
    ti_constant, ti_ai, ti_initial, ti_downstream
        Crespo-Hernandez added turbulence
        ``dI = ti_constant * a**ti_ai * I**ti_initial * (x/D)**ti_downstream`` [-].
    """

    alpha: float
    beta: float
    ka: float
    kb: float
    ad: float = 0.0
    bd: float = 0.0
    ti_constant: float = 0.73
    ti_ai: float = 0.8325
    ti_initial: float = 0.0325
    ti_downstream: float = -0.32

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float, np.floating)) or not np.isfinite(value):
                raise ConfigError(f"params.{f.name}", "a finite number", value)
            object.__setattr__(self, f.name, float(value))
        for name in ("alpha", "beta", "ka", "ti_constant"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"params.{name}", "a positive number", getattr(self, name))
        if self.kb < 0:
            raise ConfigError("params.kb", "a non-negative number", self.kb)

    def to_dict(self) -> dict[str, float]:
        """Plain mapping of every parameter."""
        return asdict(self)

    def with_overrides(self, overrides: Mapping[str, Any]) -> WakeParams:
        """A copy with some parameters replaced; unknown keys raise :class:`ConfigError`.

        Parameters
        ----------
        overrides
            New values by parameter name.
        """
        known = {f.name for f in fields(self)}
        unknown = set(overrides) - known
        if unknown:
            raise ConfigError("params", f"keys among {sorted(known)}", sorted(unknown))
        return replace(self, **{k: float(v) for k, v in overrides.items()})

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any]) -> WakeParams:
        """Build from a mapping, rejecting unknown keys and naming missing ones.

        Parameters
        ----------
        mapping
            Values by parameter name; ``alpha``, ``beta``, ``ka`` and ``kb`` are required.
        """
        known = {f.name for f in fields(cls)}
        unknown = set(mapping) - known
        if unknown:
            raise ConfigError("params", f"keys among {sorted(known)}", sorted(unknown))
        required = {"alpha", "beta", "ka", "kb"}
        missing = required - set(mapping)
        if missing:
            raise ConfigError(
                "params", f"values for {sorted(required)}", f"missing {sorted(missing)}"
            )
        return cls(**mapping)


#: FLORIS v4.7's Crespo-Hernandez constants as its input files set them (defaults, gch.yaml);
#: the class default ``ti_constant`` is 0.9.
CRESPO_HERNANDEZ_FLORIS: dict[str, float] = dict(
    ti_constant=0.5, ti_ai=0.8, ti_initial=0.1, ti_downstream=-0.32
)


class _ParameterSets(Mapping):
    """Read-only view of every registered formulation's named sets, ``{model: {name: set}}``."""

    def __getitem__(self, model: str) -> Mapping[str, WakeParams]:
        from robustwf.wake.registry import FORMULATION_MODULES, get_formulation

        if model not in FORMULATION_MODULES:
            raise KeyError(model)
        return get_formulation(model).parameter_sets

    def __iter__(self) -> Iterator[str]:
        from robustwf.wake.registry import names

        return iter(names())

    def __len__(self) -> int:
        from robustwf.wake.registry import names

        return len(names())


#: Named parameter sets, per formulation: a view of each registered formulation's
#: ``parameter_sets`` (defined in its module of :mod:`robustwf.wake.formulations`).
PARAMETER_SETS: Mapping[str, Mapping[str, WakeParams]] = _ParameterSets()

#: Calibration bounds of the paper's Table (bastankhah2016 form).
PAPER_BOUNDS: dict[str, tuple[float, float]] = {
    "alpha": (5.80e-1, 9.28),
    "beta": (3.85e-2, 6.16e-1),
    "ka": (9.59e-2, 1.53),
    "kb": (9.25e-4, 1.48e-2),
    "ad": (-1.0, 1.0),
    "bd": (-4.00e-2, -2.50e-3),
}


def parameter_set(model: str, name: str) -> WakeParams:
    """A named parameter set of a formulation (``PARAMETER_SETS[model][name]``).

    Parameters
    ----------
    model
        The formulation's name (``"bastankhah2016"``, ``"floris-gauss"``).
    name
        The set's name (``"paper"``, ``"florisse_m"``, ``"floris_v4"``).
    """
    if model not in PARAMETER_SETS:
        raise ConfigError("model", f"one of {sorted(PARAMETER_SETS)}", model)
    from robustwf.wake.registry import get_formulation

    return get_formulation(model).parameter_set(name)
