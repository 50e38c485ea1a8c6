"""Readers of SOWFA and OpenFOAM outputs.

SOWFA ``turbineOutput``
    ``postProcessing/turbineOutput/<start time>/<quantity>`` (one folder per restart). Each
    file has one header line ``#Turbine    Time(s)    dt(s)    <quantity> (<unit>)`` and then
    one row per turbine and time step, ``turbine time dt value [value ...]`` (several values
    for per-blade quantities such as ``bladePitch`` in some SOWFA versions), with a blank line
    after each time step (SOWFA ``horizontalAxisWindTurbinesADM/ALM::printOutputFiles``).
    ``nacYaw`` is the nacelle heading in compass degrees (``standardToCompass``).
OpenFOAM ``surfaces`` function object (v1912)
    ``raw``: one file per field and surface, ``<field>_<surface>.raw``, whose first line is
    ``#  <field>  POINT_DATA <n>`` (or ``FACE_DATA``), the second the column names
    ``#  x  y  z  <field>`` (``<field>_x <field>_y <field>_z`` for vectors), then n rows.
    ``vtk``: one ``<surface>.vtp`` per surface with every field, XML PolyData with
    base64-encoded binary (default) or ASCII arrays; or legacy ``.vtk`` (``legacy true``).
OpenFOAM ``probes`` and ``volFieldValue``
    Comment lines starting with ``#`` then ``time value ...``, vectors in parentheses.
"""

from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from robustwf.errors import DataError

__all__ = [
    "SOWFA_QUANTITIES",
    "Surface",
    "grid_surface",
    "read_probes",
    "read_raw_surface",
    "read_sowfa_file",
    "read_sowfa_turbine_output",
    "read_surface_folder",
    "read_vol_field_value",
    "read_vtk_surface",
]

#: SOWFA turbineOutput file name -> (schema variable, scale to SI). File names differ between
#: SOWFA versions (e.g. ``rotorPower`` and ``powerRotor``); all known spellings are listed.
SOWFA_QUANTITIES: dict[str, tuple[str, float]] = {
    "powerGenerator": ("power", 1.0),
    "generatorPower": ("power", 1.0),
    "powerRotor": ("power_rotor", 1.0),
    "rotorPower": ("power_rotor", 1.0),
    "rotorTorque": ("torque_rotor", 1.0),
    "torqueRotor": ("torque_rotor", 1.0),
    "generatorTorque": ("torque_generator", 1.0),
    "torqueGen": ("torque_generator", 1.0),
    "thrust": ("thrust", 1.0),
    "rotorThrust": ("thrust", 1.0),
    "rotorAxialForce": ("thrust", 1.0),
    "rotorSpeed": ("rotor_speed", 1.0),
    "rotorSpeedFiltered": ("rotor_speed_filtered", 1.0),
    "rotorAzimuth": ("azimuth", 1.0),
    "bladePitch": ("pitch", 1.0),
    "nacYaw": ("nacelle_heading", 1.0),
}

_SOWFA_HEADER = re.compile(r"^#\s*Turbine\s+Time\(s\)\s+dt\(s\)\s*(.*)$")


def read_sowfa_file(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                                str]:
    """Read one SOWFA turbineOutput file.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    turbine, time, dt, values, quantity
        Row-wise turbine index (R,), time [s] (R,), time step [s] (R,), values (R,) (the mean
        over the row's values for per-blade quantities), and the header's quantity text.

    Raises
    ------
    DataError
        If the header line is not ``#Turbine    Time(s)    dt(s)    <quantity>`` or a row
        does not have at least four numbers.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(str(path), "an existing SOWFA turbineOutput file", "missing")
    lines = path.read_text().splitlines()
    if not lines:
        raise DataError(str(path), "a header line '#Turbine    Time(s)    dt(s)    ...'",
                        "an empty file")
    m = _SOWFA_HEADER.match(lines[0].strip())
    if m is None:
        raise DataError(f"{path.name} header", "'#Turbine    Time(s)    dt(s)    <quantity>'",
                        lines[0][:80])
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        try:
            values = [float(v) for v in text.split()]
        except ValueError as err:
            raise DataError(f"{path.name} line {number}", "numbers 'turbine time dt value'",
                            text[:80]) from err
        if len(values) < 4:
            raise DataError(f"{path.name} line {number}", "at least 4 columns", text[:80])
        rows.append((values[0], values[1], values[2], float(np.mean(values[3:]))))
    if not rows:
        raise DataError(str(path), "at least one data row", "none")
    arr = np.asarray(rows)
    return arr[:, 0].astype(int), arr[:, 1], arr[:, 2], arr[:, 3], m.group(1).strip()


def read_sowfa_turbine_output(directory: str | Path, quantities: Iterable[str] | None = None,
                              wind_direction: float | None = 270.0) -> xr.Dataset:
    """Read a SOWFA ``turbineOutput`` folder into a :data:`~robustwf.hifi.schema.TIMESERIES`
    dataset.

    Parameters
    ----------
    directory
        The ``turbineOutput`` folder (holding one sub-folder per start time) or one start-time
        folder.
    quantities
        File names to read (default: every known file present, :data:`SOWFA_QUANTITIES`).
    wind_direction
        Wind direction [deg, meteorological] for converting ``nacYaw`` headings into yaw
        misalignments (``yaw``, surrogate sign); ``None`` keeps only ``nacelle_heading``.

    Returns
    -------
    xarray.Dataset
        Dims (time, turbine). Restarts are merged in time order: a folder named by its start
        time replaces the earlier folders' rows after that time.

    Raises
    ------
    DataError
        If no known file is found, a requested quantity is missing, or files disagree on the
        turbines.
    """
    from robustwf.conventions import yaw_from_compass
    from robustwf.hifi.schema import TIMESERIES, apply_schema

    root = Path(directory)
    if not root.is_dir():
        raise DataError("directory", "a SOWFA turbineOutput folder", str(root))
    subdirs = [p for p in root.iterdir() if p.is_dir() and _is_number(p.name)]
    folders = sorted(subdirs, key=lambda p: float(p.name)) if subdirs else [root]
    wanted = list(quantities) if quantities is not None else None
    if wanted is not None:
        unknown = [q for q in wanted if q not in SOWFA_QUANTITIES]
        if unknown:
            raise DataError("quantities", f"names among {sorted(SOWFA_QUANTITIES)}", unknown)
    names = wanted or sorted({p.name for f in folders for p in f.iterdir()
                              if p.name in SOWFA_QUANTITIES})
    if not names:
        raise DataError(str(root), f"files among {sorted(SOWFA_QUANTITIES)}", "none found")
    series: dict[str, dict[tuple[float, int], float]] = {}
    for name in names:
        target = SOWFA_QUANTITIES[name][0]
        found = False
        for folder in folders:
            path = folder / name
            if not path.is_file():
                continue
            found = True
            turbine, time, _, values, _ = read_sowfa_file(path)
            store = series.setdefault(target, {})
            start = float(folder.name) if _is_number(folder.name) else -np.inf
            for key in [k for k in store if k[0] > start]:
                del store[key]
            scale = SOWFA_QUANTITIES[name][1]
            store.update({(float(t), int(i)): float(v) * scale
                          for t, i, v in zip(time, turbine, values, strict=False)})
        if not found:
            raise DataError(name, f"a SOWFA file '{name}' in {root}", "missing")
    times = np.array(sorted({k[0] for s in series.values() for k in s}))
    turbines = np.array(sorted({k[1] for s in series.values() for k in s}))
    data = {}
    for target, store in series.items():
        arr = np.full((times.size, turbines.size), np.nan)
        ti = {t: i for i, t in enumerate(times)}
        tu = {t: i for i, t in enumerate(turbines)}
        for (t, i), v in store.items():
            arr[ti[t], tu[i]] = v
        data[target] = (("time", "turbine"), arr)
    if "nacelle_heading" in data and wind_direction is not None:
        data["yaw"] = (("time", "turbine"),
                       yaw_from_compass(data["nacelle_heading"][1], wind_direction))
    ds = xr.Dataset(data, coords={"time": times, "turbine": turbines},
                    attrs={"source": f"SOWFA turbineOutput {root}",
                           "wind_direction_for_yaw": "none" if wind_direction is None
                           else float(wind_direction)})
    return apply_schema(ds, TIMESERIES, float32=False)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class Surface:
    """A sampled surface: points and fields.

    Parameters
    ----------
    points
        Point coordinates [m], shape (N, 3).
    point_data
        Fields at the points: name -> (N,) or (N, 3).
    cell_data
        Fields on the faces: name -> (F,) or (F, 3).
    faces
        Face connectivity as a list of index arrays (empty for raw files).
    """

    points: np.ndarray
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    faces: tuple[np.ndarray, ...] = ()

    def field(self, name: str) -> np.ndarray:
        """A point field, or a face field when the surface holds only face data.

        Parameters
        ----------
        name
            The field.
        """
        if name in self.point_data:
            return self.point_data[name]
        if name in self.cell_data:
            return self.cell_data[name]
        raise DataError(name, f"a field among {sorted(self.point_data) + sorted(self.cell_data)}",
                        "missing")


_RAW_HEADER = re.compile(r"^#\s*(\S+)\s+(POINT_DATA|FACE_DATA)\s+(\d+)\s*$")


def read_raw_surface(path: str | Path) -> tuple[str, str, np.ndarray, np.ndarray]:
    """Read one OpenFOAM ``raw`` surface file.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    field, location, points, values
        The field name, ``"POINT_DATA"`` or ``"FACE_DATA"``, the coordinates [m] (N, 3) and
        the values (N,) or (N, 3).

    Raises
    ------
    DataError
        If the two header lines are not the raw writer's or the row count is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(str(path), "an existing raw surface file", "missing")
    with open(path) as fh:
        first = fh.readline().strip()
        second = fh.readline().strip()
    m = _RAW_HEADER.match(first)
    if m is None:
        raise DataError(f"{path.name} line 1", "'#  <field>  POINT_DATA|FACE_DATA <n>'",
                        first[:80])
    name, location, n = m.group(1), m.group(2), int(m.group(3))
    columns = second.lstrip("#").split()
    if columns[:3] != ["x", "y", "z"] or len(columns) not in (4, 6):
        raise DataError(f"{path.name} line 2", "'#  x  y  z  <field columns>'", second[:80])
    data = np.loadtxt(path, comments="#", ndmin=2)
    if data.shape != (n, len(columns)):
        raise DataError(path.name, f"{n} rows of {len(columns)} numbers", data.shape)
    values = data[:, 3] if len(columns) == 4 else data[:, 3:6]
    return name, location, data[:, :3], values


_VTK_TYPES = {"Float32": np.float32, "Float64": np.float64, "Int32": np.int32,
              "Int64": np.int64, "UInt32": np.uint32, "UInt64": np.uint64, "UInt8": np.uint8,
              "Int8": np.int8}


def _vtp_array(elem: ET.Element, header_type: str, path: Path) -> np.ndarray:
    dtype = _VTK_TYPES.get(elem.get("type", ""))
    if dtype is None:
        raise DataError(f"{path.name} DataArray {elem.get('Name')}", f"a type among "
                        f"{sorted(_VTK_TYPES)}", elem.get("type"))
    ncomp = int(elem.get("NumberOfComponents", "1"))
    fmt = elem.get("format", "ascii")
    text = (elem.text or "").strip()
    if fmt == "ascii":
        arr = np.array(text.split(), dtype=dtype)
    elif fmt == "binary":
        raw = base64.b64decode("".join(text.split()))
        hdr = np.dtype(_VTK_TYPES[header_type]).itemsize
        nbytes = int(np.frombuffer(raw[:hdr], dtype=_VTK_TYPES[header_type])[0])
        arr = np.frombuffer(raw[hdr:hdr + nbytes], dtype=np.dtype(dtype).newbyteorder("<"))
    else:
        raise DataError(f"{path.name} DataArray {elem.get('Name')}", "format ascii or binary "
                        "(appended data is not supported)", fmt)
    return arr.reshape(-1, ncomp) if ncomp > 1 else arr


def _read_vtp(path: Path) -> Surface:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise DataError(str(path), "a VTK XML PolyData file", str(err)) from err
    if root.get("type") != "PolyData":
        raise DataError(f"{path.name} VTKFile type", "'PolyData'", root.get("type"))
    if root.get("compressor"):
        raise DataError(f"{path.name} compressor", "uncompressed data", root.get("compressor"))
    header_type = root.get("header_type", "UInt32")
    piece = root.find("./PolyData/Piece")
    if piece is None:
        raise DataError(path.name, "a PolyData/Piece element", "missing")
    pts_elem = piece.find("./Points/DataArray")
    if pts_elem is None:
        raise DataError(path.name, "a Points/DataArray element", "missing")
    points = _vtp_array(pts_elem, header_type, path).astype(float).reshape(-1, 3)
    faces: tuple[np.ndarray, ...] = ()
    polys = piece.find("./Polys")
    if polys is not None:
        arrays = {e.get("Name"): _vtp_array(e, header_type, path)
                  for e in polys.findall("DataArray")}
        if "connectivity" in arrays and "offsets" in arrays:
            conn, offs = arrays["connectivity"].astype(int), arrays["offsets"].astype(int)
            starts = np.concatenate([[0], offs[:-1]])
            faces = tuple(conn[s:e] for s, e in zip(starts, offs, strict=False))
    point_data = {e.get("Name"): _vtp_array(e, header_type, path).astype(float)
                  for e in piece.findall("./PointData/DataArray")}
    cell_data = {e.get("Name"): _vtp_array(e, header_type, path).astype(float)
                 for e in piece.findall("./CellData/DataArray")}
    return Surface(points, point_data, cell_data, faces)


def _read_legacy_vtk(path: Path) -> Surface:
    tokens = path.read_text().split("\n")
    if not tokens[0].startswith("# vtk DataFile"):
        raise DataError(f"{path.name} line 1", "'# vtk DataFile Version ...'", tokens[0][:80])
    if tokens[2].strip().upper() != "ASCII":
        raise DataError(f"{path.name} line 3", "ASCII (binary legacy files are not supported)",
                        tokens[2].strip())
    words = " ".join(tokens[3:]).split()
    pos = 0

    def take(n: int) -> list[str]:
        nonlocal pos
        out = words[pos:pos + n]
        pos += n
        return out

    points = np.empty((0, 3))
    faces: list[np.ndarray] = []
    point_data: dict[str, np.ndarray] = {}
    cell_data: dict[str, np.ndarray] = {}
    field_data: dict[str, np.ndarray] = {}
    target = field_data
    while pos < len(words):
        key = words[pos].upper()
        pos += 1
        if key == "DATASET":
            take(1)
        elif key == "POINTS":
            n, _ = take(2)
            points = np.array(take(3 * int(n)), dtype=float).reshape(-1, 3)
        elif key in ("POLYGONS", "VERTICES", "LINES"):
            n, size = (int(v) for v in take(2))
            flat = np.array(take(size), dtype=int)
            i = 0
            for _ in range(n):
                k = flat[i]
                faces.append(flat[i + 1:i + 1 + k])
                i += k + 1
        elif key == "POINT_DATA":
            take(1)
            target = point_data
        elif key == "CELL_DATA":
            take(1)
            target = cell_data
        elif key == "FIELD":
            _, n = take(2)
            for _ in range(int(n)):
                name, ncomp, ntup, _ = take(4)
                arr = np.array(take(int(ncomp) * int(ntup)), dtype=float)
                target[name] = arr.reshape(int(ntup), int(ncomp)) if int(ncomp) > 1 else arr
        elif key in ("SCALARS", "VECTORS"):
            name = take(1)[0]
            take(1)
            if key == "SCALARS" and pos < len(words) and words[pos].isdigit():
                take(1)
            if key == "SCALARS" and words[pos].upper() == "LOOKUP_TABLE":
                take(2)
            n = points.shape[0] if target is point_data else len(faces)
            ncomp = 3 if key == "VECTORS" else 1
            arr = np.array(take(n * ncomp), dtype=float)
            target[name] = arr.reshape(n, 3) if ncomp == 3 else arr
        else:
            raise DataError(f"{path.name}", "a legacy VTK keyword", key)
    return Surface(points, point_data, cell_data, tuple(faces))


def read_vtk_surface(path: str | Path) -> Surface:
    """Read an OpenFOAM ``vtk`` surface.

    XML PolyData ``.vtp`` (base64 binary or ASCII, uncompressed) or legacy ASCII ``.vtk``.

    Parameters
    ----------
    path
        The file.

    Raises
    ------
    DataError
        For a missing file or an unsupported variant (named in the message).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(str(path), "an existing VTK surface file", "missing")
    with open(path, "rb") as fh:
        start = fh.read(64)
    if start.lstrip().startswith(b"<"):
        return _read_vtp(path)
    return _read_legacy_vtk(path)


def read_surface_folder(folder: str | Path, surface: str) -> Surface:
    """All fields of one surface in a ``postProcessing/<name>/<time>/`` folder.

    Its raw files, or its VTK file when there is no raw file.

    Parameters
    ----------
    folder
        The time folder.
    surface
        The surface's name.

    Raises
    ------
    DataError
        If the surface has no file, or the raw files disagree on the points.
    """
    folder = Path(folder)
    raws = sorted(folder.glob(f"*_{surface}.raw"))
    if raws:
        points = None
        point_data: dict[str, np.ndarray] = {}
        cell_data: dict[str, np.ndarray] = {}
        for path in raws:
            name, location, pts, values = read_raw_surface(path)
            if points is None:
                points = pts
            elif pts.shape != points.shape or not np.allclose(pts, points):
                raise DataError(path.name, f"the points of {raws[0].name}", "other points")
            (point_data if location == "POINT_DATA" else cell_data)[name] = values
        return Surface(points, point_data, cell_data)
    for ext in (".vtp", ".vtk"):
        path = folder / f"{surface}{ext}"
        if path.is_file():
            return read_vtk_surface(path)
    raise DataError(surface, f"a raw or VTK surface file in {folder}", "missing")


def _numbers(line: str) -> list[float]:
    return [float(v) for v in line.replace("(", " ").replace(")", " ").split()]


def read_probes(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read an OpenFOAM ``probes`` file.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    time, values, locations
        Iterations or times (K,), values (K, P) or (K, P, 3), probe locations [m] (P, 3).
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(str(path), "an existing probes file", "missing")
    locations, rows = [], []
    for line in path.read_text().splitlines():
        m = re.match(r"#\s*Probe\s+\d+\s*\(([^)]*)\)", line)
        if m:
            locations.append([float(v) for v in m.group(1).split()])
        elif line.strip() and not line.startswith("#"):
            rows.append(_numbers(line))
    if not rows or not locations:
        raise DataError(str(path), "probe locations and data rows", "none")
    arr = np.asarray(rows)
    n_p = len(locations)
    values = arr[:, 1:]
    if values.shape[1] == 3 * n_p:
        values = values.reshape(-1, n_p, 3)
    elif values.shape[1] != n_p:
        raise DataError(str(path), f"1 or 3 values per probe ({n_p} probes)", values.shape[1])
    return arr[:, 0], values, np.asarray(locations)


def read_vol_field_value(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read an OpenFOAM ``volFieldValue.dat``: times (K,) and values (K, C).

    A vector's 3 components in parentheses become 3 columns.

    Parameters
    ----------
    path
        The file.
    """
    path = Path(path)
    if not path.is_file():
        raise DataError(str(path), "an existing volFieldValue.dat file", "missing")
    rows = [_numbers(line) for line in path.read_text().splitlines()
            if line.strip() and not line.startswith("#")]
    if not rows:
        raise DataError(str(path), "data rows", "none")
    arr = np.asarray(rows)
    return arr[:, 0], arr[:, 1:]


def _tensor_grid(pts: np.ndarray, decimals: int = 4
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The tensor grid of mesh-edge points in a cut of a structured hex mesh.

    OpenFOAM's ``cuttingPlane`` (``interpolate true``) returns the cut's edge points (a
    tensor grid: every node row holds one point per node column) and, for its triangulation,
    the cut faces' centres (rows with one point fewer). Returns the node axes, the indices of
    the node points and their flat grid index, or ``None`` unless the points are exactly such
    a grid spanning the surface plus (optionally) one centre per grid cell.
    """
    a, ia, ca = np.unique(np.round(pts[:, 0], decimals), return_inverse=True,
                          return_counts=True)
    b, ib, cb = np.unique(np.round(pts[:, 1], decimals), return_inverse=True,
                          return_counts=True)
    keep_a, keep_b = ca == ca.max(), cb == cb.max()
    if keep_a.sum() < 2 or keep_b.sum() < 2:
        return None
    if not (keep_a[0] and keep_a[-1] and keep_b[0] and keep_b[-1]):
        return None
    sel = np.flatnonzero(keep_a[ia] & keep_b[ib])
    na, nb = int(keep_a.sum()), int(keep_b.sum())
    if pts.shape[0] - sel.size not in (0, (na - 1) * (nb - 1)):
        return None
    ra = np.cumsum(keep_a) - 1
    rb = np.cumsum(keep_b) - 1
    flat = ra[ia[sel]] * nb + rb[ib[sel]]
    if sel.size != na * nb or np.unique(flat).size != flat.size:
        return None
    return a[keep_a], b[keep_b], sel, flat


def _lattice_points(pts: np.ndarray, lattice: tuple[np.ndarray, np.ndarray], tol: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The points lying on the given node lattice, if every node has exactly one."""
    a, b = (np.asarray(v, dtype=float) for v in lattice)
    ia = np.clip(np.searchsorted(a, pts[:, 0]), 1, a.size - 1)
    ia = np.where(np.abs(a[ia - 1] - pts[:, 0]) < np.abs(a[ia] - pts[:, 0]), ia - 1, ia)
    ib = np.clip(np.searchsorted(b, pts[:, 1]), 1, b.size - 1)
    ib = np.where(np.abs(b[ib - 1] - pts[:, 1]) < np.abs(b[ib] - pts[:, 1]), ib - 1, ib)
    on = (np.abs(a[ia] - pts[:, 0]) < tol) & (np.abs(b[ib] - pts[:, 1]) < tol)
    sel = np.flatnonzero(on)
    flat = ia[sel] * b.size + ib[sel]
    if sel.size != a.size * b.size or np.unique(flat).size != flat.size:
        return None
    return a, b, sel, flat


def grid_surface(surface: Surface, names: Iterable[str], axes: tuple[int, int],
                 grid: tuple[np.ndarray, np.ndarray],
                 lattice: tuple[np.ndarray, np.ndarray] | None = None,
                 tol: float = 1e-3) -> dict[str, np.ndarray]:
    """Interpolate surface fields linearly onto a rectangular grid of a plane.

    A cutting plane through a structured hex mesh samples a tensor grid of edge points (plus
    face centres); that grid is interpolated bilinearly (a Delaunay triangulation of such
    lattice points has arbitrary diagonals). Other point sets are triangulated (Delaunay)
    and interpolated linearly.

    Parameters
    ----------
    surface
        The sampled surface.
    names
        Fields to interpolate; ``"U_x"``-style names pick vector components.
    axes
        Indices of the two in-plane coordinates (``(1, 2)`` for a y-z plane).
    grid
        The grid's coordinates [m] along those axes, shapes (A,) and (B,).
    lattice
        The mesh's node coordinates [m] along the two axes, when known (a cut of a graded
        block mesh); the points on them are interpolated bilinearly. Without it the lattice
        is detected from the points' row counts.
    tol
        Distance [m] within which a point lies on a lattice node.

    Returns
    -------
    dict
        name -> values (A, B); NaN outside the sampled surface.
    """
    from scipy.interpolate import LinearNDInterpolator, RegularGridInterpolator

    pts = surface.points[:, list(axes)]
    ga, gb = np.meshgrid(grid[0], grid[1], indexing="ij")
    tensor = _lattice_points(pts, lattice, tol) if lattice is not None else _tensor_grid(pts)
    out = {}
    tri = None
    for name in names:
        base, _, comp = name.partition("_")
        if comp in ("x", "y", "z") and base in {**surface.point_data, **surface.cell_data}:
            values = surface.field(base)[:, "xyz".index(comp)]
        else:
            values = surface.field(name)
        if values.shape[0] != pts.shape[0]:
            raise DataError(name, f"values at the {pts.shape[0]} points", values.shape)
        if tensor is not None:
            a, b, sel, flat = tensor
            table = np.empty(a.size * b.size)
            table[flat] = values[sel]
            interp = RegularGridInterpolator((a, b), table.reshape(a.size, b.size),
                                             bounds_error=False, fill_value=np.nan)
            out[name] = interp(np.stack([ga, gb], axis=-1))
            continue
        if tri is None:
            interp = LinearNDInterpolator(pts, values)
            tri = interp.tri
        else:
            interp = LinearNDInterpolator(tri, values)
        out[name] = interp(ga, gb)
    return out
