"""Readers of SOWFA turbineOutput files and OpenFOAM surfaces, on files in the exact formats.

``data/`` holds surfaces written by OpenFOAM v1912 itself (one tiny RANS case, the 3 D slice):
``U_x0.raw``/``k_x0.raw`` and ``x0.vtk`` (legacy ASCII) of iteration 21, ``U_x0_t20.raw`` and
``x0.vtp`` (XML, base64 binary, the vtk writer's default) of iteration 20.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robustwf.errors import DataError
from robustwf.hifi.readers import (
    grid_surface,
    read_probes,
    read_raw_surface,
    read_sowfa_file,
    read_sowfa_turbine_output,
    read_surface_folder,
    read_vol_field_value,
    read_vtk_surface,
)
from robustwf.hifi.schema import TIMESERIES, validate

DATA = Path(__file__).parent / "data"


def write_sowfa(folder: Path, name: str, quantity: str, rows: list[tuple]) -> None:
    """A turbineOutput file as SOWFA writes it: header, one row per turbine, a blank line
    after each time step."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = [f"#Turbine    Time(s)    dt(s)    {quantity}"]
    last = None
    for row in rows:
        if last is not None and row[1] != last:
            lines.append("")
        lines.append(" ".join(str(v) for v in row))
        last = row[1]
    (folder / name).write_text("\n".join(lines) + "\n\n")


def test_sowfa_file(tmp_path):
    write_sowfa(tmp_path, "powerGenerator", "generator power (W)",
                [(0, 0.5, 0.5, 1.5e6), (1, 0.5, 0.5, 1.2e6), (0, 1.0, 0.5, 1.6e6),
                 (1, 1.0, 0.5, 1.1e6)])
    turbine, time, dt, values, quantity = read_sowfa_file(tmp_path / "powerGenerator")
    np.testing.assert_array_equal(turbine, [0, 1, 0, 1])
    np.testing.assert_array_equal(time, [0.5, 0.5, 1.0, 1.0])
    np.testing.assert_array_equal(dt, 0.5)
    np.testing.assert_array_equal(values, [1.5e6, 1.2e6, 1.6e6, 1.1e6])
    assert quantity == "generator power (W)"


def test_sowfa_turbine_output_with_restart(tmp_path):
    root = tmp_path / "turbineOutput"
    for start, times in (("20000", [20000.5, 20001.0, 20001.5]), ("20001", [20001.5, 20002.0])):
        folder = root / start
        rows = [(i, t, 0.5, 1e6 * (i + 1) + t - 20000 + (0.25 if start == "20001" else 0.0))
                for t in times for i in range(3)]
        write_sowfa(folder, "powerGenerator", "generator power (W)", rows)
        write_sowfa(folder, "rotorTorque", "rotor torque (N-m)",
                    [(i, t, 0.5, 2e6) for t in times for i in range(3)])
        write_sowfa(folder, "nacYaw", "nacelle yaw angle (degrees)",
                    [(i, t, 0.5, 270.0 - 10.0 * i) for t in times for i in range(3)])
        write_sowfa(folder, "bladePitch", "blade pitch angle (degrees)",
                    [(i, t, 0.5, 1.0, 2.0, 3.0) for t in times for i in range(3)])
    ds = read_sowfa_turbine_output(root)
    validate(ds, TIMESERIES)
    np.testing.assert_array_equal(ds["time"], [20000.5, 20001.0, 20001.5, 20002.0])
    np.testing.assert_array_equal(ds["turbine"], [0, 1, 2])
    # the restart folder 20001 overrides the overlapping step 20001.5
    assert ds["power"].sel(time=20001.5, turbine=0) == pytest.approx(1e6 + 1.5 + 0.25)
    assert ds["power"].sel(time=20001.0, turbine=2) == pytest.approx(3e6 + 1.0)
    assert ds["power"].attrs["units"] == "W"
    np.testing.assert_allclose(ds["torque_rotor"], 2e6)
    np.testing.assert_allclose(ds["pitch"], 2.0)  # mean over the three blades
    np.testing.assert_allclose(ds["nacelle_heading"].isel(time=0), [270, 260, 250])
    # heading = wind direction - yaw (surrogate sign)
    np.testing.assert_allclose(ds["yaw"].isel(time=0), [0, 10, 20])
    only = read_sowfa_turbine_output(root / "20000", quantities=["rotorTorque"])
    assert list(only.data_vars) == ["torque_rotor"]


def test_sowfa_errors(tmp_path):
    (tmp_path / "thrust").write_text("Turbine Time dt thrust\n0 1 1 5\n")
    with pytest.raises(DataError, match="header"):
        read_sowfa_file(tmp_path / "thrust")
    (tmp_path / "thrust").write_text("#Turbine    Time(s)    dt(s)    thrust (N)\n0 1 1\n")
    with pytest.raises(DataError, match="line 2"):
        read_sowfa_file(tmp_path / "thrust")
    with pytest.raises(DataError, match="names among"):
        read_sowfa_turbine_output(tmp_path, quantities=["power"])
    with pytest.raises(DataError) as err:
        read_sowfa_turbine_output(tmp_path / "empty_is_not_there")
    assert err.value.field == "directory"
    with pytest.raises(DataError) as err:
        read_sowfa_turbine_output(tmp_path, quantities=["nacYaw"])
    assert err.value.field == "nacYaw"


def test_raw_surface():
    name, location, points, values = read_raw_surface(DATA / "U_x0.raw")
    assert (name, location) == ("U", "POINT_DATA")
    assert points.shape == (275, 3) and values.shape == (275, 3)
    np.testing.assert_allclose(points[:, 0], 378.0)  # the plane x = 3 D
    name, _, _, k = read_raw_surface(DATA / "k_x0.raw")
    assert name == "k" and k.shape == (275,) and np.all(k > 0)


def test_raw_surface_errors(tmp_path):
    bad = tmp_path / "U_s.raw"
    bad.write_text("# U  POINT_DATA 3\n#  x  y  z  U_x  U_y  U_z\n0 0 0 1 0 0\n")
    with pytest.raises(DataError, match="3 rows"):
        read_raw_surface(bad)
    bad.write_text("x y z U\n")
    with pytest.raises(DataError, match="line 1"):
        read_raw_surface(bad)


def test_vtk_formats_agree_with_raw():
    raw = read_surface_folder(DATA, "x0")
    assert sorted(raw.point_data) == ["U", "k"]
    legacy = read_vtk_surface(DATA / "x0.vtk")
    assert len(legacy.faces) == 468 and all(f.size == 3 for f in legacy.faces)
    np.testing.assert_allclose(legacy.points, raw.points, atol=1e-3)
    np.testing.assert_allclose(legacy.point_data["U"], raw.point_data["U"], atol=1e-4)
    np.testing.assert_allclose(legacy.point_data["k"], raw.point_data["k"], rtol=1e-5)
    xml = read_vtk_surface(DATA / "x0.vtp")
    _, _, points20, u20 = read_raw_surface(DATA / "U_x0_t20.raw")
    assert len(xml.faces) == 468
    np.testing.assert_allclose(xml.points, points20, atol=1e-4)
    np.testing.assert_allclose(xml.point_data["U"], u20, atol=1e-5)


def test_grid_surface_interpolates_the_plane():
    surf = read_surface_folder(DATA, "x0")
    y = np.linspace(-100.0, 100.0, 5)
    z = np.array([60.0, 90.0])
    g = grid_surface(surf, ["U_x", "k"], (1, 2), (y, z))
    assert g["U_x"].shape == (5, 2)
    assert np.all(np.isfinite(g["U_x"]))
    assert g["U_x"].min() < 7.5  # the wake
    inside = grid_surface(surf, ["U_x"], (1, 2), (np.array([1e5]), z))["U_x"]
    assert np.all(np.isnan(inside))
    with pytest.raises(DataError) as err:
        grid_surface(surf, ["p"], (1, 2), (y, z))
    assert err.value.field == "p"


def test_probes_and_vol_field_value(tmp_path):
    probes = tmp_path / "U"
    probes.write_text("# Probe 0 (-315 0 90)\n# Probe 1 (378 0 90)\n#       Probe 0 1\n"
                      "#  Time\n10 (7.9 0 0) (6.1 -0.1 0)\n20 (7.95 0 0) (6.2 -0.2 0.01)\n")
    t, values, locations = read_probes(probes)
    np.testing.assert_array_equal(t, [10, 20])
    assert values.shape == (2, 2, 3) and values[1, 1, 1] == -0.2
    np.testing.assert_array_equal(locations[1], [378, 0, 90])
    vfv = tmp_path / "volFieldValue.dat"
    vfv.write_text("# Region : cellZone disk0\n# Time volAverage(U)\n10 (6.5 -0.4 0.02)\n"
                   "20 (6.4 -0.4 0.03)\n")
    t, values = read_vol_field_value(vfv)
    np.testing.assert_array_equal(t, [10, 20])
    np.testing.assert_allclose(values[-1], [6.4, -0.4, 0.03])
    with pytest.raises(DataError):
        read_probes(tmp_path / "none")


def test_grid_surface_uses_the_cut_lattice():
    """A structured cut: edge points on a tensor grid plus one centre per face. The bilinear
    path reproduces a field that is linear along each axis exactly, also next to a no-slip
    wall whose vertex values are zero (a Delaunay triangulation of this lattice would pick
    arbitrary diagonals)."""
    from robustwf.hifi.readers import Surface

    yn, zn = np.arange(0.0, 100.0, 10.0), np.array([0.0, 18.0, 36.0, 54.0])
    yy, zz = np.meshgrid(yn, zn, indexing="ij")
    yc, zc = np.meshgrid(0.5 * (yn[1:] + yn[:-1]), 0.5 * (zn[1:] + zn[:-1]), indexing="ij")
    y = np.concatenate([yy.ravel(), yc.ravel()])
    z = np.concatenate([zz.ravel(), zc.ravel()])
    u = np.where(z == 0.0, 0.0, 5.0 + z / 18.0)  # zero at the wall vertices
    u[yy.size:] = 7.0  # face-centre values that must not be used
    surf = Surface(np.stack([np.full(y.size, 3.0), y, z], axis=1), {"U": np.stack(
        [u, np.zeros_like(u), np.zeros_like(u)], axis=1)})
    g = grid_surface(surf, ["U_x"], (1, 2), (np.array([5.0, 33.0, 71.0]), np.array([27.0])))
    np.testing.assert_allclose(g["U_x"][:, 0], 6.5)  # midway between 6 (18 m) and 7 (36 m)
