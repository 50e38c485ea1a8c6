"""Write and run OpenFOAM v1912 RANS actuator-disk cases (simpleFoam, k-omega SST).

This module knows OpenFOAM's dictionaries and executables; it holds no case sets (those are in
:mod:`robustwf.hifi.openfoam`). A :class:`FoamCase` is one steady RANS run: a graded
single-block mesh, a neutral log-law atmospheric inflow, any number of actuator disks, and the
sampling function objects (cross-stream slices, a hub-height plane, probes, disk averages).

Physics (the verified facts of ``shared/reference/openfoam_rans_ad.md``):

- inflow: Richards & Hoxey (1993) neutral surface layer, ``u = u*/kappa ln((z+z0)/z0)``,
  ``k = u*^2/sqrt(Cmu)``, ``omega = u*/(sqrt(Cmu) kappa (z+z0))``; the roughness ``z0`` is
  chosen so that the hub-height turbulence intensity ``sqrt(2k/3)/u`` is the requested one;
- turbulence: k-omega SST (standard k-epsilon recovers far too fast behind a disk);
- rotor: a cylinder of cells (radius D/2, about two cells thick) turned about +z by the yaw
  angle. Two disk models:

  ``"normal-force"`` (default)
      ``vectorSemiImplicitSource``: a uniform force along the rotor normal ``n``,
      ``F/rho = -1/2 A Ct (U_ref cos(gamma))^2 n`` [m^4/s^2], so a yawed disk has the lateral
      force that deflects its wake (positive yaw, ``n`` turned counter-clockwise seen from
      above, deflects the wake to -y, the surrogate's sign).
  ``"actuation-disk"``
      v1912's ``actuationDiskSource``. Its force is ``T (E . U_up)`` with ``E = diag(n)``,
      ``T = 2 rho A |U_up| a (1-a)`` and ``a = 1 - Cp/Ct``: Cp and Ct enter only through ``a``
      (so ``Cp_input = Ct (1 - a)`` with ``a = (1 - sqrt(1 - Ct))/2`` gives the intended Ct), and
      for an inflow along +x the force has no lateral component at any yaw.

Every executable needs ``WM_PROJECT_DIR`` (``/usr/share/openfoam`` for Debian's package); runs
use ``nice`` and ``mpirun --allow-run-as-root --oversubscribe -np N simpleFoam -parallel``.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from robustwf.errors import InputError

__all__ = [
    "CMU",
    "KAPPA",
    "Axis",
    "Disk",
    "FoamCase",
    "FoamRunError",
    "LogLawInflow",
    "expansion_ratio",
    "foam_environment",
    "graded_axis",
    "openfoam_available",
    "run_case",
    "write_case",
]

#: von Karman constant [-] and k-omega SST's beta* (= k-epsilon's C_mu) [-].
KAPPA = 0.41
CMU = 0.09

_HEADER = """FoamFile
{{
    version     2.0;
    format      ascii;
    class       {cls};
    location    "{loc}";
    object      {obj};
}}
"""


class FoamRunError(RuntimeError):
    """An OpenFOAM executable failed; the message names it and the tail of its log."""


def foam_environment(project_dir: str | None = None) -> dict[str, str]:
    """The environment for OpenFOAM executables: ours plus ``WM_PROJECT_DIR``.

    Parameters
    ----------
    project_dir
        OpenFOAM's installation folder; default ``$WM_PROJECT_DIR`` or ``/usr/share/openfoam``.
    """
    env = dict(os.environ)
    env["WM_PROJECT_DIR"] = project_dir or env.get("WM_PROJECT_DIR", "/usr/share/openfoam")
    return env


def openfoam_available() -> bool:
    """Whether ``simpleFoam``, ``blockMesh`` and OpenFOAM's ``etc`` folder are installed."""
    env = foam_environment()
    return all(shutil.which(exe) for exe in ("simpleFoam", "blockMesh", "topoSet")) and Path(
        env["WM_PROJECT_DIR"], "etc", "controlDict").is_file()


@dataclass(frozen=True)
class LogLawInflow:
    """Neutral atmospheric surface layer with a target hub-height turbulence intensity.

    Parameters
    ----------
    wind_speed
        Speed at ``reference_height`` [m/s].
    turbulence_intensity
        ``sqrt(2k/3)/u`` at ``reference_height`` [-]; sets the roughness length.
    reference_height
        [m] (the hub height).
    """

    wind_speed: float = 8.0
    turbulence_intensity: float = 0.06
    reference_height: float = 90.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.wind_speed) and self.wind_speed > 0):
            raise InputError("wind_speed", "a positive speed [m/s]", self.wind_speed)
        if not (0.005 <= self.turbulence_intensity <= 0.3):
            raise InputError("turbulence_intensity", "a value in [0.005, 0.3]",
                             self.turbulence_intensity)
        if not self.reference_height > 0:
            raise InputError("reference_height", "a positive height [m]", self.reference_height)

    @property
    def roughness_length(self) -> float:
        """z0 [m] such that ``sqrt(2/3) kappa / (Cmu^(1/4) ln((zh+z0)/z0))`` is the target TI."""
        log_term = math.sqrt(2.0 / 3.0) * KAPPA / (CMU**0.25 * self.turbulence_intensity)
        return self.reference_height / math.expm1(log_term)

    @property
    def friction_velocity(self) -> float:
        """u* [m/s]."""
        z0 = self.roughness_length
        return KAPPA * self.wind_speed / math.log((self.reference_height + z0) / z0)

    @property
    def tke(self) -> float:
        """Turbulent kinetic energy k [m^2/s^2], uniform with height."""
        return self.friction_velocity**2 / math.sqrt(CMU)

    def speed(self, z: np.ndarray) -> np.ndarray:
        """Streamwise speed [m/s] at heights z.

        Parameters
        ----------
        z
            Heights above ground [m].
        """
        z0 = self.roughness_length
        return self.friction_velocity / KAPPA * np.log((np.asarray(z, float) + z0) / z0)

    def omega(self, z: np.ndarray) -> np.ndarray:
        """Specific dissipation rate [1/s] at heights z.

        Parameters
        ----------
        z
            Heights above ground [m].
        """
        z0 = self.roughness_length
        return self.friction_velocity / (math.sqrt(CMU) * KAPPA * (np.asarray(z, float) + z0))


@dataclass(frozen=True)
class Disk:
    """One actuator disk.

    Parameters
    ----------
    x, y
        Rotor centre [m] (hub height is the case's).
    yaw
        Misalignment [deg], rotor normal turned counter-clockwise about +z (surrogate sign).
    ct
        Thrust coefficient [-] of the aligned rotor at ``reference_speed``.
    reference_speed
        Speed that scales the thrust [m/s]: ``T/rho = 1/2 A ct (reference_speed cos(yaw))^2``.
    """

    x: float
    y: float
    yaw: float
    ct: float
    reference_speed: float

    def __post_init__(self) -> None:
        if not abs(self.yaw) < 60.0:
            raise InputError("disk.yaw", "a misalignment in (-60, 60) deg", self.yaw)
        if not 0.0 < self.ct < 1.0:
            raise InputError("disk.ct", "a thrust coefficient in (0, 1)", self.ct)
        if not self.reference_speed > 0:
            raise InputError("disk.reference_speed", "a positive speed [m/s]",
                             self.reference_speed)

    @property
    def normal(self) -> tuple[float, float, float]:
        """Unit rotor normal (downstream-pointing) [-]."""
        g = math.radians(self.yaw)
        return (math.cos(g), math.sin(g), 0.0)

    def thrust_per_density(self, diameter: float) -> float:
        """Thrust along the normal divided by air density [m^4/s^2].

        Parameters
        ----------
        diameter
            Rotor diameter [m].
        """
        area = math.pi * diameter**2 / 4.0
        return 0.5 * area * self.ct * (self.reference_speed * math.cos(math.radians(self.yaw)))**2


@dataclass(frozen=True)
class Axis:
    """A graded mesh axis.

    Parameters
    ----------
    start
        Coordinate of the first node [m].
    segments
        Consecutive segments, each (length [m], cells, expansion ratio last/first cell).
    """

    start: float
    segments: tuple[tuple[float, int, float], ...]

    @property
    def n_cells(self) -> int:
        """Number of cells along the axis."""
        return int(sum(n for _, n, _ in self.segments))

    @property
    def end(self) -> float:
        """Coordinate of the last node [m]."""
        return self.start + sum(length for length, _, _ in self.segments)

    def nodes(self) -> np.ndarray:
        """Node coordinates [m], shape (n_cells + 1,)."""
        out = [self.start]
        for length, n, ratio in self.segments:
            r = ratio ** (1.0 / (n - 1)) if n > 1 else 1.0
            sizes = np.ones(n) if abs(r - 1.0) < 1e-12 else r ** np.arange(n)
            out.extend(out[-1] + np.cumsum(sizes / sizes.sum() * length))
        return np.asarray(out)

    def grading(self) -> str:
        """The blockMesh multi-grading entry of this axis."""
        return "(" + " ".join(f"({length:.6g} {n} {ratio:.6g})" for length, n, ratio in
                              self.segments) + ")"


def expansion_ratio(length: float, n: int, cell: float, at_start: bool) -> float:
    """blockMesh expansion ratio (last/first cell) [-] of geometrically graded cells.

    Parameters
    ----------
    length
        Length the cells span [m].
    n
        Number of cells.
    cell
        Size of the first or the last cell [m].
    at_start
        Whether ``cell`` is the first cell's size (else the last's).
    """
    if n < 1 or length <= 0 or cell <= 0:
        raise InputError("expansion_ratio", "n >= 1, positive length and cell", (length, n, cell))
    if n == 1:
        return 1.0
    if abs(length - n * cell) < 1e-9 * length:
        return 1.0
    lo, hi = (1.0 + 1e-12, 10.0) if length > n * cell else (0.1, 1.0 - 1e-12)
    for _ in range(200):
        r = 0.5 * (lo + hi)
        total = cell * (r**n - 1.0) / (r - 1.0)
        lo, hi = (r, hi) if total < length else (lo, r)
    r = 0.5 * (lo + hi)
    return r ** (n - 1) if at_start else r ** -(n - 1)


def _outer_cells(length: float, cell: float, growth: float) -> int:
    n, total, size = 0, 0.0, cell
    while total < length:
        size *= growth
        total += size
        n += 1
    return max(n, 1)


def graded_axis(start: float, fine_start: float, fine_end: float, end: float, cell: float,
                growth: float = 1.2) -> Axis:
    """An axis uniform on a fine interval and growing geometrically towards its ends.

    Parameters
    ----------
    start, end
        The axis' ends [m].
    fine_start, fine_end
        The uniformly meshed interval [m], within ``[start, end]``.
    cell
        Cell size on the fine interval [m].
    growth
        Approximate size ratio of neighbouring cells outside it [-].
    """
    if not start <= fine_start < fine_end <= end:
        raise InputError("axis", "start <= fine_start < fine_end <= end",
                         (start, fine_start, fine_end, end))
    segments = []
    if fine_start - start > 1e-9:
        length = fine_start - start
        n = _outer_cells(length, cell, growth)
        segments.append((length, n, 1.0 / expansion_ratio(length, n, cell, at_start=True)))
    n_fine = max(1, round((fine_end - fine_start) / cell))
    segments.append((fine_end - fine_start, n_fine, 1.0))
    if end - fine_end > 1e-9:
        length = end - fine_end
        n = _outer_cells(length, cell, growth)
        segments.append((length, n, expansion_ratio(length, n, cell, at_start=True)))
    return Axis(start, tuple(segments))


@dataclass(frozen=True)
class FoamCase:
    """One steady RANS actuator-disk run.

    Parameters
    ----------
    name
        Case identifier (folder name).
    disks
        The rotors (may be empty: a turbine-free background run).
    inflow
        Atmospheric inflow.
    x_axis, y_axis, z_axis
        Mesh axes [m]; z starts at the ground (0).
    diameter, hub_height
        Rotor diameter D and hub height [m].
    disk_model
        ``"normal-force"`` or ``"actuation-disk"`` (module docstring).
    disk_thickness
        Thickness of the disk's cell cylinder [m].
    iterations
        SIMPLEC iterations.
    slices_x
        Positions of the cross-stream (y-z) sampling planes [m].
    hub_plane
        Also sample the whole hub-height plane.
    probes
        Probe points (x, y, z) [m] for the convergence history.
    n_procs
        MPI ranks.
    surface_formats
        Formats the ``surfaces`` function objects write (``"raw"``, ``"vtk"``).
    write_interval
        Iterations between writes of the fields and samples (default: ``iterations``).
    """

    name: str
    disks: tuple[Disk, ...]
    inflow: LogLawInflow
    x_axis: Axis
    y_axis: Axis
    z_axis: Axis
    diameter: float = 126.0
    hub_height: float = 90.0
    disk_model: str = "normal-force"
    disk_thickness: float = 31.5
    iterations: int = 400
    slices_x: tuple[float, ...] = ()
    hub_plane: bool = False
    probes: tuple[tuple[float, float, float], ...] = ()
    n_procs: int = 2
    surface_formats: tuple[str, ...] = ("raw",)
    write_interval: int | None = None

    def __post_init__(self) -> None:
        if self.disk_model not in ("normal-force", "actuation-disk"):
            raise InputError("disk_model", "'normal-force' or 'actuation-disk'", self.disk_model)
        if self.z_axis.start != 0.0:
            raise InputError("z_axis.start", "0 (the ground)", self.z_axis.start)
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise InputError("iterations", "a positive integer", self.iterations)
        if not (isinstance(self.n_procs, int) and self.n_procs >= 1):
            raise InputError("n_procs", "a positive integer", self.n_procs)
        for fmt in self.surface_formats:
            if fmt not in ("raw", "vtk"):
                raise InputError("surface_formats", "'raw' and/or 'vtk'", self.surface_formats)

    @property
    def n_cells(self) -> int:
        """Number of cells of the mesh."""
        return self.x_axis.n_cells * self.y_axis.n_cells * self.z_axis.n_cells


def _write(path: Path, cls: str, loc: str, obj: str, body: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(_HEADER.format(cls=cls, loc=loc, obj=obj) + body)


def _vec(v: Sequence[float]) -> str:
    return "(" + " ".join(f"{c:.6f}" for c in v) + ")"


def _block_mesh(case: FoamCase) -> str:
    x0, x1 = case.x_axis.start, case.x_axis.end
    y0, y1 = case.y_axis.start, case.y_axis.end
    z0, z1 = case.z_axis.start, case.z_axis.end
    n = (case.x_axis.n_cells, case.y_axis.n_cells, case.z_axis.n_cells)
    return f"""// {n[0]} x {n[1]} x {n[2]} = {case.n_cells} cells
convertToMeters 1;
vertices
(
    ({x0} {y0} {z0}) ({x1} {y0} {z0}) ({x1} {y1} {z0}) ({x0} {y1} {z0})
    ({x0} {y0} {z1}) ({x1} {y0} {z1}) ({x1} {y1} {z1}) ({x0} {y1} {z1})
);
blocks
(
    hex (0 1 2 3 4 5 6 7) ({n[0]} {n[1]} {n[2]})
    simpleGrading ({case.x_axis.grading()} {case.y_axis.grading()} {case.z_axis.grading()})
);
edges ();
boundary
(
    inlet  {{ type patch; faces ((0 4 7 3)); }}
    outlet {{ type patch; faces ((2 6 5 1)); }}
    ground {{ type wall;  faces ((0 3 2 1)); }}
    top    {{ type patch; faces ((4 5 6 7)); }}
    sides  {{ type patch; faces ((1 5 4 0) (3 7 6 2)); }}
);
mergePatchPairs ();
"""


def _topo_set(case: FoamCase) -> str:
    actions = []
    for i, disk in enumerate(case.disks):
        n = disk.normal
        c = (disk.x, disk.y, case.hub_height)
        h = 0.5 * case.disk_thickness
        p1 = tuple(c[k] - h * n[k] for k in range(3))
        p2 = tuple(c[k] + h * n[k] for k in range(3))
        actions.append(f"""    {{ name disk{i}Set; type cellSet; action new; source cylinderToCell;
      p1 {_vec(p1)}; p2 {_vec(p2)}; radius {case.diameter / 2.0}; }}
    {{ name disk{i}; type cellZoneSet; action new; source setToCellZone; set disk{i}Set; }}""")
    return "actions\n(\n" + "\n".join(actions) + "\n);\n"


def _fv_options(case: FoamCase) -> str:
    area = math.pi * case.diameter**2 / 4.0
    parts = []
    for i, disk in enumerate(case.disks):
        n = disk.normal
        if case.disk_model == "normal-force":
            t = disk.thrust_per_density(case.diameter)
            force = tuple(-t * c for c in n)
            parts.append(f"// disk {i}: yaw {disk.yaw:g} deg, Ct {disk.ct:.6f} "
                         f"at {disk.reference_speed:.4f} m/s,\n"
                         f"""// T/rho = {t:.3f} m^4/s^2 along n = {_vec(n)}
disk{i}
{{
    type            vectorSemiImplicitSource;
    selectionMode   cellZone;
    cellZone        disk{i};
    volumeMode      absolute;
    injectionRateSuSp
    {{
        U           ({_vec(force)} 0);
    }}
}}
""")
        else:
            a = 0.5 * (1.0 - math.sqrt(1.0 - disk.ct))
            cp_input = disk.ct * (1.0 - a)
            up = (disk.x - 2.5 * case.diameter, disk.y, case.hub_height)
            parts.append(f"// disk {i}: actuationDiskSource, a = 1 - Cp/Ct = {a:.6f} "
                         f"gives Ct {disk.ct:.6f}\n"
                         f"""disk{i}
{{
    type            actuationDiskSource;
    fields          (U);
    selectionMode   cellZone;
    cellZone        disk{i};
    diskDir         {_vec(n)};
    Cp              {cp_input:.6f};
    Ct              {disk.ct:.6f};
    diskArea        {area:.3f};
    upstreamPoint   {_vec(up)};
}}
""")
    return "\n".join(parts) if parts else "// no turbine\n"


def _fields(case: FoamCase) -> dict[str, tuple[str, str, str, str]]:
    inflow = case.inflow
    u, z0 = inflow.wind_speed, inflow.roughness_length
    k = inflow.tke
    om = float(inflow.omega(np.array(case.hub_height)))
    abl = f"""        flowDir         (1 0 0);
        zDir            (0 0 1);
        Uref            {u};
        Zref            {inflow.reference_height};
        z0              uniform {z0:.8g};
        zGround         uniform 0;
        kappa           {KAPPA};
        Cmu             {CMU};
"""
    return {
        "U": ("volVectorField", "[0 1 -1 0 0 0 0]", f"uniform ({u} 0 0)", f"""
    inlet
    {{
        type            atmBoundaryLayerInletVelocity;
{abl}        value           uniform ({u} 0 0);
    }}
    outlet          {{ type inletOutlet; inletValue uniform (0 0 0); value uniform ({u} 0 0); }}
    ground          {{ type noSlip; }}
    top             {{ type slip; }}
    sides           {{ type slip; }}
"""),
        "k": ("volScalarField", "[0 2 -2 0 0 0 0]", f"uniform {k:.8g}", f"""
    inlet
    {{
        type            atmBoundaryLayerInletK;
{abl}        value           uniform {k:.8g};
    }}
    outlet          {{ type inletOutlet; inletValue uniform {k:.8g}; value uniform {k:.8g}; }}
    ground          {{ type kqRWallFunction; value uniform {k:.8g}; }}
    top             {{ type slip; }}
    sides           {{ type slip; }}
"""),
        "omega": ("volScalarField", "[0 0 -1 0 0 0 0]", f"uniform {om:.8g}", f"""
    inlet           {{ type fixedValue; value uniform {om:.8g}; }}
    outlet          {{ type inletOutlet; inletValue uniform {om:.8g}; value uniform {om:.8g}; }}
    ground          {{ type omegaWallFunction; value uniform {om:.8g}; }}
    top             {{ type slip; }}
    sides           {{ type slip; }}
"""),
        "nut": ("volScalarField", "[0 2 -1 0 0 0 0]", "uniform 0", f"""
    inlet           {{ type calculated; value uniform 0; }}
    outlet          {{ type calculated; value uniform 0; }}
    ground
    {{
        type            nutkAtmRoughWallFunction;
        z0              uniform {z0:.8g};
        Cmu             {CMU};
        kappa           {KAPPA};
        value           uniform 0;
    }}
    top             {{ type calculated; value uniform 0; }}
    sides           {{ type calculated; value uniform 0; }}
"""),
        "p": ("volScalarField", "[0 2 -2 0 0 0 0]", "uniform 0", """
    inlet           { type zeroGradient; }
    outlet          { type fixedValue; value uniform 0; }
    ground          { type zeroGradient; }
    top             { type slip; }
    sides           { type slip; }
"""),
    }


def _surfaces_block(name: str, surfaces: list[tuple[str, tuple[float, float, float],
                                                     tuple[float, float, float]]],
                    fmt: str) -> str:
    entries = "\n".join(
        f"""            {sname}
            {{
                type        cuttingPlane;
                planeType   pointAndNormal;
                pointAndNormalDict {{ point {_vec(point)}; normal {_vec(normal)}; }}
                interpolate true;
            }}""" for sname, point, normal in surfaces)
    return f"""    {name}
    {{
        type            surfaces;
        libs            ("libsampling.so");
        writeControl    writeTime;
        interpolationScheme cellPoint;
        surfaceFormat   {fmt};
        fields          (U k);
        surfaces
        (
{entries}
        );
    }}
"""


def _control_dict(case: FoamCase) -> str:
    functions = []
    if case.probes:
        pts = " ".join(_vec(p) for p in case.probes)
        functions.append(f"""    probes
    {{
        type            probes;
        libs            ("libsampling.so");
        writeControl    timeStep;
        writeInterval   10;
        fields          (U);
        probeLocations  ({pts});
    }}
""")
    for i, _ in enumerate(case.disks):
        functions.append(f"""    disk{i}Average
    {{
        type            volFieldValue;
        libs            ("libfieldFunctionObjects.so");
        writeControl    timeStep;
        writeInterval   10;
        writeFields     false;
        log             false;
        regionType      cellZone;
        name            disk{i};
        operation       volAverage;
        fields          (U);
    }}
""")
    for fmt in case.surface_formats:
        suffix = "" if fmt == "raw" else "_" + fmt
        if case.slices_x:
            surfaces = [(f"x{j}", (x, 0.0, case.hub_height), (1.0, 0.0, 0.0))
                        for j, x in enumerate(case.slices_x)]
            functions.append(_surfaces_block("slices" + suffix, surfaces, fmt))
        if case.hub_plane:
            functions.append(_surfaces_block(
                "hubPlane" + suffix, [("zHub", (0.0, 0.0, case.hub_height + 0.05),
                                       (0.0, 0.0, 1.0))], fmt))
    return f"""application     simpleFoam;
startFrom       latestTime;
startTime       0;
stopAt          endTime;
endTime         {case.iterations};
deltaT          1;
writeControl    timeStep;
writeInterval   {case.write_interval or case.iterations};
purgeWrite      1;
writeFormat     ascii;
writePrecision  8;
writeCompression off;
timeFormat      general;
timePrecision   6;
runTimeModifiable false;

functions
{{
{"".join(functions)}}}
"""


_FV_SCHEMES = """ddtSchemes      { default steadyState; }
gradSchemes     { default Gauss linear; grad(U) cellLimited Gauss linear 1; }
divSchemes
{
    default         none;
    div(phi,U)      bounded Gauss linearUpwind grad(U);
    div(phi,k)      bounded Gauss limitedLinear 1;
    div(phi,omega)  bounded Gauss limitedLinear 1;
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}
laplacianSchemes { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes   { default corrected; }
wallDist        { method meshWave; }
"""

_FV_SOLUTION = """solvers
{
    p { solver GAMG; smoother GaussSeidel; tolerance 1e-7; relTol 0.05; }
    "(U|k|omega)" { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-8; relTol 0.1; }
}
SIMPLE
{
    consistent      yes;
    nNonOrthogonalCorrectors 0;
}
relaxationFactors
{
    equations { U 0.9; "(k|omega)" 0.7; }
}
"""


def write_case(case: FoamCase, directory: str | Path) -> Path:
    """Write every dictionary of a case into a folder (replaced if it exists).

    Returns the case folder. The initial fields in ``0.orig`` are uniform; :func:`run_case`
    replaces them by the log-law profile once the mesh exists.

    Parameters
    ----------
    case
        The case.
    directory
        The case folder.
    """
    root = Path(directory)
    if root.exists():
        shutil.rmtree(root)
    (root / "system").mkdir(parents=True)
    _write(root / "system/blockMeshDict", "dictionary", "system", "blockMeshDict",
           _block_mesh(case))
    _write(root / "system/topoSetDict", "dictionary", "system", "topoSetDict", _topo_set(case))
    _write(root / "system/controlDict", "dictionary", "system", "controlDict",
           _control_dict(case))
    _write(root / "system/fvSchemes", "dictionary", "system", "fvSchemes", _FV_SCHEMES)
    _write(root / "system/fvSolution", "dictionary", "system", "fvSolution", _FV_SOLUTION)
    _write(root / "system/decomposeParDict", "dictionary", "system", "decomposeParDict",
           f"numberOfSubdomains {case.n_procs};\nmethod simple;\n"
           f"simpleCoeffs {{ n ({case.n_procs} 1 1); delta 0.001; }}\n")
    _write(root / "constant/fvOptions", "dictionary", "constant", "fvOptions", _fv_options(case))
    _write(root / "constant/transportProperties", "dictionary", "constant",
           "transportProperties", "transportModel Newtonian;\nnu 1.5e-05;\n")
    _write(root / "constant/turbulenceProperties", "dictionary", "constant",
           "turbulenceProperties",
           "simulationType RAS;\nRAS\n{\n    RASModel kOmegaSST;\n    turbulence on;\n"
           "    printCoeffs on;\n}\n")
    for name, (cls, dims, internal, bcs) in _fields(case).items():
        _write(root / "0.orig" / name, cls, "0", name,
               f"dimensions {dims};\ninternalField {internal};\nboundaryField\n{{{bcs}"
               f'    "proc.*" {{ type processor; }}\n}}\n')
    return root


def _run(args: list[str], cwd: Path, log: str, nice: int) -> None:
    cmd = (["nice", "-n", str(nice)] if nice else []) + args
    with open(cwd / log, "w") as fh:
        proc = subprocess.run(cmd, check=False, cwd=cwd, stdout=fh, stderr=subprocess.STDOUT,
                              env=foam_environment())
    if proc.returncode != 0:
        tail = (cwd / log).read_text()[-1500:]
        raise FoamRunError(f"{args[0]} failed in {cwd} (exit {proc.returncode}); end of "
                           f"{log}:\n{tail}")


_LIST_RE = r"nonuniform\s+List<vector>\s*(\d+)\s*\("


def _read_vectors(text: str, start: int) -> np.ndarray:
    m = re.compile(_LIST_RE).search(text, start)
    if m is None:
        raise FoamRunError("no nonuniform vector list found in the cell-centre file")
    n = int(m.group(1))
    end = text.index("\n)", m.end())
    body = text[m.end():end].replace("(", " ").replace(")", " ")
    return np.array(body.split(), dtype=float).reshape(n, 3)


def _replace_internal(path: Path, kind: str, values: np.ndarray) -> None:
    text = path.read_text()
    if kind == "vector":
        rows = "\n".join(f"({v:.6g} 0 0)" for v in values)
    else:
        rows = "\n".join(f"{v:.6g}" for v in values)
    body = f"internalField nonuniform List<{kind}> {values.size}\n(\n{rows}\n);"
    path.write_text(re.sub(r"internalField\s+uniform[^;]*;", lambda _m: body, text, count=1))


def initialise_fields(case: FoamCase, root: Path) -> None:
    """Replace the uniform initial fields by the log-law profile (needs ``0/C`` written by
    ``postProcess -func writeCellCentres``) and write the omega inlet profile."""
    text = (root / "0/C").read_text()
    centres = _read_vectors(text, 0)
    z = centres[:, 2]
    inflow = case.inflow
    _replace_internal(root / "0/U", "vector", inflow.speed(z))
    _replace_internal(root / "0/k", "scalar", np.full(z.size, inflow.tke))
    _replace_internal(root / "0/omega", "scalar", inflow.omega(z))
    inlet = _read_vectors(text, text.index("inlet", text.index("boundaryField")))
    om = inflow.omega(inlet[:, 2])
    otext = (root / "0/omega").read_text()
    i = otext.index("inlet", otext.index("boundaryField"))
    j = otext.index("value", i)
    k = otext.index(";", j)
    rows = "\n".join(f"{v:.6g}" for v in om)
    otext = otext[:j] + f"value nonuniform List<scalar> {om.size}\n(\n{rows}\n)" + otext[k:]
    (root / "0/omega").write_text(otext)
    for extra in ("C", "Cx", "Cy", "Cz", "V"):
        (root / "0" / extra).unlink(missing_ok=True)


def run_case(case: FoamCase, directory: str | Path, nice: int = 19, keep_fields: bool = False,
             stages: Sequence[int] | None = None,
             update: Callable[[Path, int], FoamCase] | None = None) -> dict[str, float]:
    """Write, mesh, initialise and solve ``case`` in ``directory``; keep ``postProcessing``.

    Parameters
    ----------
    case
        The run.
    directory
        Case folder (replaced); outside the repository.
    nice
        Niceness of every executable (19: yield to everything else on the machine).
    keep_fields
        Keep the mesh and the solved fields; by default only ``postProcessing``, the logs and
        ``system``/``constant`` dictionaries remain.
    stages
        Iterations per stage (default: one stage of ``case.iterations``). Between stages
        ``update(directory, stage)`` returns the case with new disks, whose ``fvOptions``
        replace the old ones before the solver restarts from the last iteration.
    update
        See ``stages``.

    Returns
    -------
    dict
        Wall times [s]: ``mesh``, ``solve``, ``total``.

    Raises
    ------
    FoamRunError
        If an executable fails (the message holds the end of its log).
    """
    stages = tuple(int(n) for n in (stages or (case.iterations,)))
    if any(n < 1 for n in stages) or (len(stages) > 1 and update is None):
        raise InputError("stages", "positive iteration counts, with an update function for "
                         "more than one stage", stages)
    ends = np.cumsum(stages)
    interval = math.gcd(*stages)
    t0 = time.perf_counter()
    current = replace(case, iterations=int(ends[0]), write_interval=interval)
    root = write_case(current, directory)
    _run(["blockMesh"], root, "log.blockMesh", nice)
    _run(["topoSet"], root, "log.topoSet", nice)
    shutil.copytree(root / "0.orig", root / "0")
    _run(["postProcess", "-func", "writeCellCentres", "-time", "0"], root,
         "log.writeCellCentres", nice)
    initialise_fields(case, root)
    t1 = time.perf_counter()
    if case.n_procs > 1:
        _run(["decomposePar", "-force"], root, "log.decomposePar", nice)
    for k, end in enumerate(ends):
        if k > 0:
            current = replace(update(root, k), iterations=int(end), write_interval=interval)
            _write(root / "constant/fvOptions", "dictionary", "constant", "fvOptions",
                   _fv_options(current))
            _write(root / "system/controlDict", "dictionary", "system", "controlDict",
                   _control_dict(current))
        log = f"log.simpleFoam.{k}" if len(stages) > 1 else "log.simpleFoam"
        if case.n_procs > 1:
            _run(["mpirun", "--allow-run-as-root", "--oversubscribe", "-np",
                  str(case.n_procs), "simpleFoam", "-parallel"], root, log, nice)
        else:
            _run(["simpleFoam"], root, log, nice)
    t2 = time.perf_counter()
    if not keep_fields:
        for path in root.iterdir():
            if path.is_dir() and (path.name.startswith("processor")
                                  or re.fullmatch(r"[0-9.e+-]+", path.name)
                                  or path.name == "0.orig"):
                shutil.rmtree(path)
        shutil.rmtree(root / "constant/polyMesh", ignore_errors=True)
    return {"mesh": t1 - t0, "solve": t2 - t1, "total": time.perf_counter() - t0}
