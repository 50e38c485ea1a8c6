"""The OpenFOAM case writer without OpenFOAM: mesh grading, inflow, disks, dictionaries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robustwf.errors import InputError
from robustwf.hifi import foam
from robustwf.hifi.openfoam import (
    GeneratorSettings,
    SingleCase,
    background_case,
    calibration_cases,
    single_turbine_case,
)


@pytest.mark.parametrize("at_start", [True, False])
def test_expansion_ratio_gives_the_end_cell(at_start):
    length, n, cell = 300.0, 8, 15.75
    ratio = foam.expansion_ratio(length, n, cell, at_start)
    axis = foam.Axis(0.0, ((length, n, ratio),))
    sizes = np.diff(axis.nodes())
    assert sizes.sum() == pytest.approx(length)
    assert (sizes[0] if at_start else sizes[-1]) == pytest.approx(cell, rel=1e-6)
    assert sizes[-1] / sizes[0] == pytest.approx(ratio, rel=1e-9)


def test_graded_axis_is_uniform_in_the_fine_region():
    d = 126.0
    axis = foam.graded_axis(-3 * d, -d, 11 * d, 12 * d, d / 8)
    nodes = axis.nodes()
    assert nodes[0] == pytest.approx(-3 * d) and nodes[-1] == pytest.approx(12 * d)
    fine = np.diff(nodes[(nodes >= -d - 1e-6) & (nodes <= 11 * d + 1e-6)])
    np.testing.assert_allclose(fine, d / 8, rtol=1e-9)
    sizes = np.diff(nodes)
    assert np.all(sizes[1:] / sizes[:-1] < 1.25) and np.all(sizes[1:] / sizes[:-1] > 0.8)
    with pytest.raises(InputError):
        foam.graded_axis(0.0, 10.0, 5.0, 20.0, 1.0)


@pytest.mark.parametrize("ti", [0.03, 0.06, 0.10])
def test_log_law_inflow_has_the_target_ti(ti):
    inflow = foam.LogLawInflow(8.0, ti, 90.0)
    u_hub = float(inflow.speed(np.array(90.0)))
    assert u_hub == pytest.approx(8.0)
    assert math.sqrt(2.0 * inflow.tke / 3.0) / u_hub == pytest.approx(ti)
    # omega = k^(1/2) / (Cmu^(1/4) kappa z): the log-law equilibrium
    z = np.array([10.0, 90.0])
    expected = math.sqrt(inflow.tke) / (foam.CMU**0.25 * foam.KAPPA * (z + inflow.roughness_length))
    np.testing.assert_allclose(inflow.omega(z), expected, rtol=1e-12)
    with pytest.raises(InputError):
        foam.LogLawInflow(8.0, 0.9)


def test_disk_thrust_and_normal():
    d = 126.0
    disk = foam.Disk(0.0, 0.0, 30.0, 0.8, 8.0)
    n = disk.normal
    assert n[0] == pytest.approx(math.cos(math.radians(30))) and n[1] > 0
    area = math.pi * d**2 / 4
    assert disk.thrust_per_density(d) == pytest.approx(0.5 * area * 0.8 * (8 * n[0]) ** 2)
    for bad in ({"yaw": 70.0}, {"ct": 1.2}, {"reference_speed": 0.0}):
        kwargs = {"x": 0.0, "y": 0.0, "yaw": 0.0, "ct": 0.8, "reference_speed": 8.0} | bad
        with pytest.raises(InputError):
            foam.Disk(**kwargs)


def test_calibration_set_is_the_papers():
    cases = calibration_cases()
    assert len(cases) == 22
    assert sorted({c.turbulence_intensity for c in cases}) == [0.06, 0.10]
    yawed = [c.yaw for c in cases if c.pitch == 0 and c.turbulence_intensity == 0.06]
    assert yawed == [-30, -20, -10, 0, 10, 20, 30]
    pitched = [c.pitch for c in cases if c.pitch > 0 and c.turbulence_intensity == 0.06]
    assert pitched == [1, 2, 3, 4]
    assert len({c.label for c in cases}) == 22


@pytest.mark.parametrize("model", ["actuation-disk", "normal-force"])
def test_written_case_dictionaries(tmp_path, model):
    s = GeneratorSettings(disk_model=model)
    case = single_turbine_case(SingleCase(20.0, 2.0, 0.06), s)
    ct = case.disks[0].ct
    assert 0.6 < ct < 0.72  # derated by 2 deg of pitch (Ct(8 m/s, 0 deg) = 0.787)
    root = foam.write_case(case, tmp_path / "case")
    fvo = (root / "constant/fvOptions").read_text()
    n = case.disks[0].normal
    if model == "actuation-disk":
        a = 0.5 * (1 - math.sqrt(1 - ct))
        assert "actuationDiskSource" in fvo
        assert f"diskDir         ({n[0]:.6f} {n[1]:.6f} 0.000000)" in fvo
        assert f"Cp              {ct * (1 - a):.6f}" in fvo
    else:
        assert "vectorSemiImplicitSource" in fvo
        t = case.disks[0].thrust_per_density(s.diameter)
        assert f"({-t * n[0]:.6f} {-t * n[1]:.6f}" in fvo
    topo = (root / "system/topoSetDict").read_text()
    assert "cylinderToCell" in topo and f"radius {s.diameter / 2}" in topo
    control = (root / "system/controlDict").read_text()
    assert "kOmegaSST" in (root / "constant/turbulenceProperties").read_text()
    assert control.count("cuttingPlane") == 4
    assert f"endTime         {s.iterations};" in control
    block = (root / "system/blockMeshDict").read_text()
    assert f"= {case.n_cells} cells" in block
    for field in ("U", "k", "omega", "nut", "p"):
        assert (root / "0.orig" / field).is_file()
    assert "atmBoundaryLayerInletVelocity" in (root / "0.orig/U").read_text()


def test_background_case_has_no_disk(tmp_path):
    case = background_case(0.10, GeneratorSettings())
    assert case.disks == () and case.name == "background_ti100"
    root = foam.write_case(case, tmp_path / "bg")
    assert "no turbine" in (root / "constant/fvOptions").read_text()


def test_case_and_run_argument_errors(tmp_path):
    s = GeneratorSettings()
    case = background_case(0.06, s)
    with pytest.raises(InputError):
        foam.FoamCase(**{**case.__dict__, "disk_model": "rotor"})
    with pytest.raises(InputError):
        foam.run_case(case, tmp_path / "x", stages=(10, 10))
