"""Rotor grids: the points a rotor is averaged over, with their area weights.

Three grids, one protocol (``offsets(diameter) -> (dy, dz)`` [m] and ``averaging() -> (w_thrust,
thrust_cubic, w_power)``), all usable by :func:`robustwf.solver.evaluate` and the flow sampling:

- :class:`RotorGrid`: FLORIS's ``turbine_grid``, an ``n x n`` square spanning
  ``+-radius_ratio * R`` with equal weights. Its corners lie at ``radius_ratio * sqrt(2) * R``; a
  grid with corners outside the disc is refused unless ``allow_outside_disc=True``.
- :class:`CubatureGrid`: FLORIS 4.7's ``turbine_cubature_grid`` (``TurbineCubatureGrid``), a polar
  product rule with ``n**2`` points inside the disc and area weights ``A_i / n``.
- :class:`PolarGrid`: ``rings x azimuths`` points at the area centroids of equal-area rings and
  equal azimuth sectors, so every point carries the same area.

Averages. The rotor-equivalent speed of the power is the area-weighted cubic mean
``(sum w u**3 / sum w)**(1/3)`` (the power is the disc integral of ``u**3``); robustwf uses it, by
default, for the power and for the thrust table. ``CubatureGrid(average="floris")`` reproduces
FLORIS 4.7 instead: the thrust coefficient and the induction from the weighted *arithmetic* mean
(``simple-cubature``) and the power from the *unweighted* cubic mean (``get_turbine_powers``
passes no averaging method). On a square grid both averages are the plain cubic mean.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from robustwf.errors import InputError

__all__ = ["RotorGrid", "CubatureGrid", "PolarGrid", "CUBATURE_AVERAGES", "rotor_grid_from_spec"]

#: Averagings of :class:`CubatureGrid`: ``"area"`` (weighted cubic mean, robustwf's default)
#: and ``"floris"`` (FLORIS 4.7's mixture, see the module docstring).
CUBATURE_AVERAGES = ("area", "floris")

# FLORIS 4.7 TurbineCubatureGrid.get_cubature_coefficients (core/grid.py): for each order N the
# signed radii r [R], sin and cos of the azimuths t, q [-] and the radial weights A [-].
_CUBATURE = {
    1: (
        (0.0,),
        (0.0,),
        (1.0,),
        (1.0,),
    ),
    2: (
        (-0.7071067811865476, 0.7071067811865476,),
        (-0.7071067811865476, 0.7071067811865476,),
        (0.7071067811865476, 0.7071067811865476,),
        (0.5, 0.5,),
    ),
    3: (
        (-0.816496580927726, 0.0, 0.816496580927726,),
        (-0.8660254037844386, 0.0, 0.8660254037844386,),
        (0.5, 1.0, 0.5,),
        (0.375, 0.25, 0.375,),
    ),
    4: (
        (-0.8880738339771153, -0.45970084338098305, 0.45970084338098305, 0.8880738339771153,),
        (-0.9238795325112867, -0.3826834323650898, 0.3826834323650898, 0.9238795325112867,),
        (0.3826834323650898, 0.9238795325112867, 0.9238795325112867, 0.3826834323650898,),
        (0.25, 0.25, 0.25, 0.25,),
    ),
    5: (
        (-0.9192110607898046, -0.595861582686518, 0.0, 0.595861582686518, 0.9192110607898046,),
        (-0.9510565162951535, -0.5877852522924731, 0.0, 0.5877852522924731, 0.9510565162951535,),
        (0.30901699437494745, 0.8090169943749475, 1.0, 0.8090169943749475, 0.30901699437494745,),
        (0.18820153135023363, 0.2562429130942108, 0.1111111111111111, 0.2562429130942108,
         0.18820153135023363),
    ),
    6: (
        (-0.9419651451198934, -0.7071067811865476, -0.3357106870197288, 0.3357106870197288,
         0.7071067811865476, 0.9419651451198934),
        (-0.9659258262890683, -0.7071067811865476, -0.25881904510252074, 0.25881904510252074,
         0.7071067811865476, 0.9659258262890683),
        (0.25881904510252074, 0.7071067811865476, 0.9659258262890683, 0.9659258262890683,
         0.7071067811865476, 0.25881904510252074),
        (0.1388888888888889, 0.2222222222222222, 0.1388888888888889, 0.1388888888888889,
         0.2222222222222222, 0.1388888888888889),
    ),
    7: (
        (-0.9546790248493449, -0.7684615381131741, -0.4608042298407784, 0.0, 0.4608042298407784,
         0.7684615381131741, 0.9546790248493449),
        (-0.9749279121818236, -0.7818314824680298, -0.4338837391175581, 0.0, 0.4338837391175581,
         0.7818314824680298, 0.9749279121818236),
        (0.2225209339563144, 0.6234898018587335, 0.9009688679024191, 1.0, 0.9009688679024191,
         0.6234898018587335, 0.2225209339563144),
        (0.11023110558838418, 0.19409673442158595, 0.16442215999002988, 0.0625,
         0.16442215999002988, 0.19409673442158595, 0.11023110558838418),
    ),
    8: (
        (-0.9646596061808674, -0.8185294874300059, -0.5744645143153508, -0.2634992299855423,
         0.2634992299855423, 0.5744645143153508, 0.8185294874300059, 0.9646596061808674),
        (-0.9807852804032304, -0.8314696123025452, -0.5555702330196022, -0.19509032201612828,
         0.19509032201612828, 0.5555702330196022, 0.8314696123025452, 0.9807852804032304),
        (0.19509032201612828, 0.5555702330196022, 0.8314696123025452, 0.9807852804032304,
         0.9807852804032304, 0.8314696123025452, 0.5555702330196022, 0.19509032201612828),
        (0.08696371128436346, 0.16303628871563652, 0.16303628871563652, 0.08696371128436346,
         0.08696371128436346, 0.16303628871563652, 0.16303628871563652, 0.08696371128436346),
    ),
    9: (
        (-0.971028219922306, -0.85038637475084, -0.6452980455813292, -0.37384470618664717, 0.0,
         0.37384470618664717, 0.6452980455813292, 0.85038637475084, 0.971028219922306),
        (-0.984807753012208, -0.8660254037844386, -0.6427876096865394, -0.3420201433256687, 0.0,
         0.3420201433256687, 0.6427876096865394, 0.8660254037844386, 0.984807753012208),
        (0.17364817766693036, 0.5, 0.766044443118978, 0.9396926207859084, 1.0, 0.9396926207859084,
         0.766044443118978, 0.5, 0.17364817766693036),
        (0.07185678039561297, 0.14067800757473103, 0.15591326148787063, 0.11155195054178538, 0.04,
         0.11155195054178538, 0.15591326148787063, 0.14067800757473103, 0.07185678039561297),
    ),
    10: (
        (-0.9762632447087886, -0.8770602345636481, -0.7071067811865476, -0.48038041690639144,
         -0.2165873427295972, 0.2165873427295972, 0.48038041690639144, 0.7071067811865476,
         0.8770602345636481, 0.9762632447087886),
        (-0.9876883405951378, -0.8910065241883679, -0.7071067811865476, -0.4539904997395468,
         -0.15643446504023087, 0.15643446504023087, 0.4539904997395468, 0.7071067811865476,
         0.8910065241883679, 0.9876883405951378),
        (0.15643446504023087, 0.4539904997395468, 0.7071067811865476, 0.8910065241883679,
         0.9876883405951378, 0.9876883405951378, 0.8910065241883679, 0.7071067811865476,
         0.4539904997395468, 0.15643446504023087),
        (0.05923172126404727, 0.11965716762484162, 0.14222222222222222, 0.11965716762484162,
         0.05923172126404727, 0.05923172126404727, 0.11965716762484162, 0.14222222222222222,
         0.11965716762484162, 0.05923172126404727),
    ),
}


def _frozen(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    for a in arrays:
        a.flags.writeable = False
    return arrays


@dataclass(frozen=True)
class RotorGrid:
    """Square grid of ``n x n`` rotor points spanning ``+-radius_ratio * R``, equal weights.

    The defaults are FLORIS's ``TurbineGrid`` (n = 3, radius_ratio = 0.5).

    Parameters
    ----------
    n
        Points per side.
    radius_ratio
        Half-width of the grid as a fraction of the rotor radius R [-].
    allow_outside_disc
        Accept a grid whose corners lie outside the rotor disc (``radius_ratio * sqrt(2) > 1``
        with ``n >= 2``); such a grid averages free stream beside the rotor into it.
    """

    n: int = 3
    radius_ratio: float = 0.5
    allow_outside_disc: bool = False

    def __post_init__(self) -> None:
        r = self.radius_ratio
        if isinstance(r, bool) or not isinstance(r, (int, float, np.floating)) or not (
            math.isfinite(r) and r >= 0
        ):
            raise InputError("rotor_grid.radius_ratio", "a non-negative number [-]", r)
        if (
            not self.allow_outside_disc
            and isinstance(self.n, (int, np.integer))
            and self.n >= 2
            and r * math.sqrt(2.0) > 1.0 + 1e-12
        ):
            raise InputError(
                "rotor_grid.radius_ratio",
                "at most 1/sqrt(2) = 0.7071 so that every point of the square lies on the rotor "
                "disc (or allow_outside_disc=True)",
                r,
            )

    @property
    def n_points(self) -> int:
        """Number of points P = n**2."""
        return int(self.n) ** 2

    def offsets(self, diameter: float) -> tuple[np.ndarray, np.ndarray]:
        """Lateral and vertical offsets of the P = n*n points [m], each shape (P,).

        Parameters
        ----------
        diameter
            Rotor diameter [m].
        """
        if not (isinstance(self.n, (int, np.integer)) and self.n >= 1):
            raise InputError("rotor_grid.n", "a positive integer", self.n)
        return _square_grid(int(self.n), float(self.radius_ratio), float(diameter))

    def averaging(self) -> tuple[np.ndarray, bool, np.ndarray]:
        """Weights of the thrust average, whether it is cubic, and weights of the power average.

        All weights are 1 (the plain cubic mean, FLORIS's ``cubic-mean``).
        """
        ones = _ones(self.n_points)
        return ones, True, ones


@lru_cache(maxsize=64)
def _ones(n_p: int) -> np.ndarray:
    return _frozen(np.ones(n_p))[0]


@lru_cache(maxsize=64)
def _square_grid(n: int, radius_ratio: float, diameter: float) -> tuple[np.ndarray, np.ndarray]:
    half = radius_ratio * diameter / 2.0
    line = np.zeros(1) if n == 1 else np.linspace(-half, half, n)
    dy, dz = np.meshgrid(line, line, indexing="ij")
    return _frozen(dy.ravel(), dz.ravel())


@dataclass(frozen=True)
class CubatureGrid:
    """FLORIS 4.7's ``turbine_cubature_grid``: ``n**2`` points on the disc with area weights.

    Point ``k = i*n + j`` sits at ``(r_i q_j, r_i t_j) R``; its weight is ``A_i / n`` (the weights
    sum to 1). For odd ``n`` the ``n`` hub points coincide; they are kept, as FLORIS keeps them.

    Parameters
    ----------
    n
        Order of the rule, 1 .. 10 (FLORIS's ``turbine_grid_points``).
    average
        ``"area"`` (default): the area-weighted cubic mean for thrust and power; ``"floris"``:
        FLORIS 4.7's weighted arithmetic mean for thrust and unweighted cubic mean for power.
    """

    n: int = 3
    average: str = "area"

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or not (
            1 <= self.n <= 10
        ):
            raise InputError("rotor_grid.n", "an integer in [1, 10] (FLORIS's cubature orders)",
                             self.n)
        if self.average not in CUBATURE_AVERAGES:
            raise InputError("rotor_grid.average", " or ".join(map(repr, CUBATURE_AVERAGES)),
                             self.average)

    @property
    def n_points(self) -> int:
        """Number of points P = n**2."""
        return int(self.n) ** 2

    def offsets(self, diameter: float) -> tuple[np.ndarray, np.ndarray]:
        """Lateral and vertical offsets of the P = n**2 points [m], each shape (P,).

        Parameters
        ----------
        diameter
            Rotor diameter [m].
        """
        return _cubature_grid(int(self.n), float(diameter))

    def area_weights(self) -> np.ndarray:
        """Area weights of the points [-], shape (P,), summing to 1 (FLORIS's
        ``cubature_weights``)."""
        return _cubature_weights(int(self.n))

    def averaging(self) -> tuple[np.ndarray, bool, np.ndarray]:
        """Weights of the thrust average, whether it is cubic, and weights of the power average.

        ``"area"``: area weights, cubic, area weights; ``"floris"``: area weights, arithmetic,
        equal weights.
        """
        w = self.area_weights()
        if self.average == "floris":
            return w, False, _ones(self.n_points)
        return w, True, w


@lru_cache(maxsize=64)
def _cubature_grid(n: int, diameter: float) -> tuple[np.ndarray, np.ndarray]:
    r, t, q, _ = (np.array(v, dtype=float) for v in _CUBATURE[n])
    return _frozen(np.kron(r, q) * diameter / 2.0, np.kron(r, t) * diameter / 2.0)


@lru_cache(maxsize=16)
def _cubature_weights(n: int) -> np.ndarray:
    a = np.array(_CUBATURE[n][3], dtype=float)
    return _frozen(np.kron(a, np.ones(n)) * (np.pi / n) / np.pi)[0]


@dataclass(frozen=True)
class PolarGrid:
    """``rings x azimuths`` points, one at the area centroid radius of each of ``rings``
    equal-area rings and ``azimuths`` equal sectors: every point carries the same area.

    Ring ``i`` sits at ``sqrt((i + 1/2) / rings) R``; azimuth ``j`` at
    ``2 pi (j + 1/2) / azimuths`` from the +y axis (counter-clockwise towards +z).

    Parameters
    ----------
    rings
        Number of equal-area rings.
    azimuths
        Points per ring.
    """

    rings: int = 3
    azimuths: int = 8

    def __post_init__(self) -> None:
        for name in ("rings", "azimuths"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise InputError(f"rotor_grid.{name}", "a positive integer", v)

    @property
    def n_points(self) -> int:
        """Number of points P = rings * azimuths."""
        return int(self.rings) * int(self.azimuths)

    def offsets(self, diameter: float) -> tuple[np.ndarray, np.ndarray]:
        """Lateral and vertical offsets of the P points [m], each shape (P,).

        Parameters
        ----------
        diameter
            Rotor diameter [m].
        """
        return _polar_grid(int(self.rings), int(self.azimuths), float(diameter))

    def averaging(self) -> tuple[np.ndarray, bool, np.ndarray]:
        """Weights of the thrust average, whether it is cubic, and weights of the power average
        (equal areas: all weights 1, the cubic mean)."""
        ones = _ones(self.n_points)
        return ones, True, ones


@lru_cache(maxsize=64)
def _polar_grid(rings: int, azimuths: int, diameter: float) -> tuple[np.ndarray, np.ndarray]:
    radius = np.sqrt((np.arange(rings) + 0.5) / rings) * diameter / 2.0
    theta = 2.0 * np.pi * (np.arange(azimuths) + 0.5) / azimuths
    return _frozen(np.outer(radius, np.cos(theta)).ravel(), np.outer(radius, np.sin(theta)).ravel())


_GRID_SPEC = re.compile(
    r"^(?:cubature(?P<c>\d+)|polar(?P<rings>\d+)x(?P<az>\d+)"
    r"|square(?P<n>\d+)(?:r(?P<r>\d*\.?\d+))?(?P<outside>\+outside)?)$"
)


def rotor_grid_from_spec(spec: str) -> RotorGrid | CubatureGrid | PolarGrid:
    """The rotor grid of a spec string.

    ``"cubature<n>"``: :class:`CubatureGrid` of order n (FLORIS 4.7's
    ``turbine_cubature_grid``, area weights); ``"polar<rings>x<azimuths>"``:
    :class:`PolarGrid`; ``"square<n>"`` or ``"square<n>r<ratio>"``: an
    n x n :class:`RotorGrid` spanning ``+-ratio R`` (default 0.5,
    FLORIS's ``turbine_grid``), refused when its corners leave the disc unless the spec ends in
    ``"+outside"`` (``"square5r1.0+outside"`` is the emulator's grid before issue 15).

    Parameters
    ----------
    spec
        The spec.

    Raises
    ------
    InputError
        A spec of none of these forms, or a square grid reaching outside the disc without
        ``+outside`` (field ``rotor_grid``).
    """
    m = _GRID_SPEC.match(spec) if isinstance(spec, str) else None
    if m is None:
        raise InputError("rotor_grid", "'cubature<n>', 'polar<rings>x<azimuths>' or "
                         "'square<n>[r<ratio>][+outside]'", spec)
    try:
        if m["c"] is not None:
            return CubatureGrid(int(m["c"]))
        if m["rings"] is not None:
            return PolarGrid(int(m["rings"]), int(m["az"]))
        ratio = 0.5 if m["r"] is None else float(m["r"])
        return RotorGrid(int(m["n"]), ratio, allow_outside_disc=m["outside"] is not None)
    except InputError as err:
        raise InputError("rotor_grid", f"{err.expected} (in {spec!r})", spec) from err
