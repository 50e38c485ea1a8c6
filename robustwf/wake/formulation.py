"""A wake formulation as data: parameters, named sets, bounds and compiled pieces.

A :class:`Formulation` is a frozen object. Its Python side names the parameters, their type,
the named parameter sets and the calibration bounds; its :class:`Pieces` are the compiled scalar
functions the solver's sweep and the flow sampling are built from (one specialisation per set of
pieces, :mod:`robustwf.wake.kernel`). Adding a formulation is one file in
:mod:`robustwf.wake.formulations` that defines ``FORMULATION`` and one line in
:data:`robustwf.wake.registry.FORMULATION_MODULES`.

The signatures of the pieces (``prm`` is the formulation's parameter vector of one scenario,
``src`` the tuple ``source`` returns; angles in deg, lengths in m):

========================  ==================================================================
piece                     call and result
========================  ==================================================================
``thrust``                ``(ct, yaw) -> (ct_wake, a)``: from the projected ``Ct r cos(gamma)``
                          of the thrust table to the wake's thrust coefficient and the axial
                          induction [-]
``source``                ``(prm, yaw, ct, ti, diameter) -> src``: what the deficit and the
                          deflection share per source (near-wake length, expansion, ...)
``deflection``            ``(prm, src, dx, yaw, ct, ti, diameter) -> delta`` [m]
``deficit``               ``(prm, src, dx, dy, dz, yaw, ct, ti, diameter) -> deficit`` [-]
``add_deficit``           ``(total, v) -> total``: one more wake's speed deficit ``v`` [m/s]
``combined_deficit``      ``(total) -> deficit`` [m/s]: the combined deficit of all wakes
``rotor_fraction``        ``(src, dx, dyc, delta, yaw, diameter, hits, n_p) -> f`` [-]: the
                          part of a target rotor in the wake (``hits`` of its ``n_p`` points
                          have a speed deficit above ``in_wake_deficit``)
``added_ti``              ``(prm, a, ti_ambient, ti_source, dx, diameter, reach) -> dI`` [-],
                          zero beyond ``reach`` rotor diameters
``combine_ti``            ``(ti, added, ambient) -> ti`` [-]
``per_point_ti``          ``True``: one TI per rotor point; ``False``: one per rotor
``ti_lateral_reach``      added TI reaches rotor points with ``|dy| <`` this many D (``inf``)
``in_wake_deficit``       speed deficit [m/s] above which a rotor point counts as a hit
========================  ==================================================================

Transverse velocities (``transverse=True``, FLORIS's Gauss-Curl hybrid): the sweep then keeps
the lateral and vertical velocities ``v, w`` [m/s] at every rotor point, and four more pieces act
(``u_rotor`` is the unweighted cubic mean of the source's rotor points, ``u_inf`` the mean free
stream over the rotor points, ``z`` a height above ground [m]):

========================  ==================================================================
``transverse_source``     ``(prm, yaw, ct, ai, u_rotor, u_inf, diameter, hub, shear) -> tsrc``:
                          the vortex strengths of a source
``transverse_velocity``   ``(tsrc, dx, dy, z, hub, diameter, u_inf, dudz) -> (v, w)`` [m/s]
                          induced by a source at a point ``dx >= 0`` downstream (0 upstream)
``steering_velocity``     ``(tsrc, dy, z, hub, diameter) -> (v_top, v_bottom, v_core)`` at one
                          point of the source's own rotor [m/s]
``added_yaw``             ``(v_mean, v_top, v_bottom, v_core) -> deg``: secondary steering
                          from rotor means; the deflection uses ``yaw + added_yaw``
``mixing``                ``(u_rotor, ti_point0, v_mean, w_mean) -> dI`` [-]: added to the
                          source's TI (every point) before its velocity deficit
========================  ==================================================================

With ``transverse=True`` the deflection gets the steered yaw and the TI before mixing, the
deficit the yaw and the TI after it, and the reported TI is the one after mixing.

The kernels receive the parameters of a scenario as a tuple (``prm[i]`` is the i-th field of the
formulation's parameter type), so that the pieces take only scalars and inline fully.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, fields, replace
from functools import cached_property, lru_cache
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from robustwf.errors import ConfigError

__all__ = ["Pieces", "Formulation", "param_vector"]


@dataclass(frozen=True)
class Pieces:
    """The compiled functions of a formulation: what a kernel specialisation is built from.

    Two equal ``Pieces`` share one compiled kernel. Every function is a numba function (or a
    numba ufunc called with scalars), best ``@numba.njit(cache=True, inline="always")`` so that
    the kernels inline it; see the module docstring for their signatures. The registered
    formulations decorate with :func:`robustwf.wake._jit.inline` (the same, but numba is
    imported only when a kernel is needed) and give each piece a NumPy twin
    (:func:`robustwf.wake._jit.twin`) for the numba-free sweep of
    :mod:`robustwf.wake.sweep_numpy`; pieces without twins run with numba only.

    Parameters
    ----------
    label
        Name of this set of pieces (letters, digits, ``_``, ``-``, ``=`` and ``.``); it names
        the kernels and their on-disk cache files.
    thrust, source, deflection, deficit, add_deficit, combined_deficit, rotor_fraction
        Compiled functions, see the module docstring.
    added_ti, combine_ti
        Compiled functions of the added turbulence and its combination.
    per_point_ti
        One turbulence intensity per rotor point (``True``) or per rotor (``False``).
    ti_lateral_reach
        Lateral reach of the added turbulence from the source hub [D]; ``inf`` for none.
    in_wake_deficit
        Speed deficit [m/s] above which a rotor point is in the wake (counted for
        ``rotor_fraction``).
    n_params
        Length of the parameter vector; filled in by :class:`Formulation` from its parameter
        type.
    transverse
        Keep transverse velocities and use the five pieces below (see the module docstring).
    transverse_source, transverse_velocity, steering_velocity, added_yaw, mixing
        Compiled functions of the transverse velocities, secondary steering and yaw-added
        mixing; ``None`` unless ``transverse``.
    """

    label: str
    thrust: Callable
    source: Callable
    deflection: Callable
    deficit: Callable
    add_deficit: Callable
    combined_deficit: Callable
    rotor_fraction: Callable
    added_ti: Callable
    combine_ti: Callable
    per_point_ti: bool
    ti_lateral_reach: float
    in_wake_deficit: float = 0.05
    n_params: int | None = None
    transverse: bool = False
    transverse_source: Callable | None = None
    transverse_velocity: Callable | None = None
    steering_velocity: Callable | None = None
    added_yaw: Callable | None = None
    mixing: Callable | None = None

    def __post_init__(self) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_.=-]+", self.label):
            raise ConfigError("pieces.label", "letters, digits, '_', '-', '=' or '.'", self.label)
        object.__setattr__(self, "transverse", bool(self.transverse))
        if self.transverse:
            for name in _TRANSVERSE_PIECES:
                if getattr(self, name) is None:
                    raise ConfigError(f"pieces.{name}", "a compiled function (transverse=True)",
                                      None)
        object.__setattr__(self, "per_point_ti", bool(self.per_point_ti))
        object.__setattr__(self, "ti_lateral_reach", float(self.ti_lateral_reach))
        object.__setattr__(self, "in_wake_deficit", float(self.in_wake_deficit))

    @cached_property
    def sweep(self) -> Callable:
        """The compiled sweep of these pieces (:func:`robustwf.wake.kernel.make_sweep`)."""
        from robustwf.wake.kernel import make_sweep

        return make_sweep(self)

    @cached_property
    def sample(self) -> Callable:
        """The compiled flow sampling of these pieces (:func:`robustwf.wake.kernel.make_sample`)."""
        from robustwf.wake.kernel import make_sample

        return make_sample(self)

    def namespace(self) -> dict[str, Any]:
        """The pieces by name, as the kernels see them (the transverse ones only if used)."""
        skip = {"label", "n_params"} | (set() if self.transverse else set(_TRANSVERSE_PIECES))
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


_TRANSVERSE_PIECES = ("transverse_source", "transverse_velocity", "steering_velocity",
                      "added_yaw", "mixing")


@lru_cache(maxsize=None)
def _field_names(params_type: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(params_type))


def param_vector(params: Any) -> np.ndarray:
    """The fields of a parameter dataclass in their declared order, shape (N,) [mixed units].

    Parameters
    ----------
    params
        A parameter dataclass instance (e.g. :class:`~robustwf.wake.params.WakeParams`).
    """
    return np.array([float(getattr(params, k)) for k in _field_names(type(params))])


def _frozen(mapping: Mapping) -> Mapping:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True)
class Formulation:
    """A wake formulation: parameter names and sets, calibration bounds and compiled pieces.

    Parameters
    ----------
    name
        Registry name (``"bastankhah2016"``).
    summary
        One line describing the formulation and its source.
    pieces
        The compiled functions of the default variant.
    params_type
        The frozen dataclass of the parameters; its fields, in order, are the parameter vector
        the kernels receive.
    parameter_sets
        Named parameter sets (instances of ``params_type``).
    default_set
        Name of the set used when none is given.
    bounds
        Calibration bounds by parameter name, ``(low, high)``; names in ``bounds_per_metre``
        are given per rotor diameter and scaled by it (see :meth:`calibration_bounds`).
    bounds_per_metre
        Parameters in metres whose ``bounds`` are given in rotor diameters.
    options
        Variants: ``{option: {value: {piece name: function}}}``; the first value of each option
        is the default (see :meth:`variant`).
    ti_range
        Added turbulence acts up to this many rotor diameters downstream [-] (a run-time
        argument of the kernels, not part of the specialisation).
    floris_peer
        FLORIS 4.7 ``wake.model_strings`` this formulation reproduces (the oracle and the speed
        benchmark run against it), or ``None``.
    selected
        The chosen value of every option (filled with the defaults).
    """

    name: str
    summary: str
    pieces: Pieces
    params_type: type
    parameter_sets: Mapping[str, Any] = field(hash=False)
    default_set: str
    bounds: Mapping[str, tuple[float, float]] = field(hash=False)
    bounds_per_metre: frozenset[str] = frozenset()
    options: Mapping[str, Mapping[str, Mapping[str, Callable]]] = field(
        default_factory=dict, hash=False
    )
    ti_range: float = 15.0
    floris_peer: Mapping[str, str] | None = field(default=None, hash=False)
    selected: Mapping[str, str] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameter_sets", _frozen(self.parameter_sets))
        object.__setattr__(self, "bounds", _frozen(self.bounds))
        object.__setattr__(self, "bounds_per_metre", frozenset(self.bounds_per_metre))
        object.__setattr__(
            self, "options", _frozen({k: _frozen(v) for k, v in self.options.items()})
        )
        if self.floris_peer is not None:
            object.__setattr__(self, "floris_peer", _frozen(self.floris_peer))
        chosen = {k: next(iter(v)) for k, v in self.options.items()}
        chosen.update(self.selected)
        object.__setattr__(self, "selected", _frozen(chosen))
        names = set(self.param_names)
        if self.pieces.n_params != self.n_params:
            object.__setattr__(self, "pieces", replace(self.pieces, n_params=self.n_params))
        for set_name, params in self.parameter_sets.items():
            if not isinstance(params, self.params_type):
                raise ConfigError(
                    f"{self.name}.parameter_sets.{set_name}", self.params_type.__name__, params
                )
        if self.default_set not in self.parameter_sets:
            raise ConfigError(
                f"{self.name}.default_set", f"one of {sorted(self.parameter_sets)}",
                self.default_set,
            )
        unknown = (set(self.bounds) | self.bounds_per_metre) - names
        if unknown:
            raise ConfigError(f"{self.name}.bounds", f"keys among {sorted(names)}", sorted(unknown))
        if not self.ti_range >= 0:
            raise ConfigError(f"{self.name}.ti_range", "a non-negative number [D]", self.ti_range)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the parameters, in the order of the parameter vector."""
        return _field_names(self.params_type)

    @property
    def n_params(self) -> int:
        """Length of the parameter vector."""
        return len(_field_names(self.params_type))

    @property
    def defaults(self) -> Any:
        """The default parameter set."""
        return self.parameter_sets[self.default_set]

    def parameter_set(self, name: str) -> Any:
        """A named parameter set.

        Parameters
        ----------
        name
            One of :attr:`parameter_sets`.
        """
        if name not in self.parameter_sets:
            raise ConfigError("params", f"one of {sorted(self.parameter_sets)} for {self.name}",
                              name)
        return self.parameter_sets[name]

    def resolve(self, params: Any = None) -> Any:
        """Parameters from a set name, an instance of :attr:`params_type` or ``None`` (default).

        Parameters
        ----------
        params
            A set name, a parameter object or ``None``.
        """
        if params is None:
            return self.defaults
        if isinstance(params, str):
            return self.parameter_set(params)
        if not isinstance(params, self.params_type):
            raise ConfigError("params", f"a {self.params_type.__name__} or a set name", params)
        return params

    def param_vector(self, params: Any) -> np.ndarray:
        """The parameter vector, shape (:attr:`n_params`,).

        Parameters
        ----------
        params
            A parameter object, a set name or ``None`` (see :meth:`resolve`).
        """
        return param_vector(self.resolve(params))

    def calibration_bounds(self, diameter: float) -> dict[str, tuple[float, float]]:
        """Calibration bounds in the parameters' own units.

        Parameters
        ----------
        diameter
            Rotor diameter [m], scaling the bounds of :attr:`bounds_per_metre`.
        """
        return {
            k: tuple(b * diameter for b in v) if k in self.bounds_per_metre else tuple(v)
            for k, v in self.bounds.items()
        }

    def variant(self, **choices: str) -> Formulation:
        """The formulation with some options chosen (e.g. ``ti_combination="max"``).

        Parameters
        ----------
        **choices
            Option name to value, among :attr:`options`.
        """
        if all(self.selected.get(k, None) == v for k, v in choices.items()):
            return self
        selected = dict(self.selected)
        for option, value in choices.items():
            if option not in self.options:
                raise ConfigError(option, f"an option of {self.name} among {sorted(self.options)}",
                                  value)
            allowed = self.options[option]
            if value not in allowed:
                raise ConfigError(option, " or ".join(repr(v) for v in allowed), value)
            selected[option] = value
        if selected == dict(self.selected):
            return self
        overrides: dict[str, Callable] = {}
        for option, value in selected.items():
            overrides.update(self.options[option][value])
        label = ".".join(
            [self.name]
            + [f"{k}={v}" for k, v in selected.items() if v != next(iter(self.options[k]))]
        )
        pieces = replace(self.pieces, label=label, **overrides)
        return replace(self, pieces=pieces, selected=selected)
