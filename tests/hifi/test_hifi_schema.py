"""The high-fidelity dataset schemas: attributes, validation errors that name the variable, and
atomic NetCDF round trips."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from robustwf.errors import DataError
from robustwf.hifi.schema import (
    FARM_FLOW,
    SLICES,
    TIMESERIES,
    apply_schema,
    case_settings,
    load,
    save,
    validate,
)


def slices_dataset(n_case: int = 2) -> xr.Dataset:
    y = np.linspace(-252.0, 252.0, 5)
    z = np.array([30.0, 90.0, 150.0])
    x_d = np.array([3.0, 5.0, 7.0, 10.0])
    shape = (n_case, x_d.size, y.size, z.size)
    u = 8.0 - np.exp(-((y[None, None, :, None] / 100.0) ** 2)) * np.ones(shape)
    ds = xr.Dataset(
        {"u": (SLICES.dims, u), "u_background": (SLICES.dims, np.full(shape, 8.0))},
        coords={
            "case": [f"c{i}" for i in range(n_case)], "x_D": x_d, "y": y, "z": z,
            "yaw": ("case", np.linspace(-10, 10, n_case)), "pitch": ("case", np.zeros(n_case)),
            "inflow": ("case", ["abl"] * n_case), "wind_speed": ("case", np.full(n_case, 8.0)),
            "turbulence_intensity": ("case", np.full(n_case, 0.06)),
            "rotor_diameter": ("case", np.full(n_case, 126.0)),
            "hub_height": ("case", np.full(n_case, 90.0)),
        },
        attrs={"case_settings": '{"iterations": 120}'},
    )
    return apply_schema(ds, SLICES)


def test_apply_schema_sets_cf_attributes_and_float32():
    ds = slices_dataset()
    assert ds["u"].dtype == np.float32
    assert ds["u"].attrs["units"] == "m/s"
    assert ds["u"].attrs["long_name"] == "time-averaged streamwise velocity"
    assert ds["yaw"].attrs["units"] == "deg"
    assert ds["x_D"].attrs["units"] == "1"
    assert ds.attrs["robustwf_schema"] == SLICES.name
    validate(ds, SLICES)


def test_netcdf_round_trip(tmp_path):
    ds = slices_dataset(3)
    path = save(ds, tmp_path / "slices.nc", SLICES)
    back = load(path)
    xr.testing.assert_identical(back, ds)
    assert case_settings(back) == {"iterations": 120}
    assert not [p for p in tmp_path.iterdir() if p.name != "slices.nc"]


@pytest.mark.parametrize("name", ["u", "yaw", "x_D", "hub_height", "wind_speed"])
def test_missing_variable_is_named(tmp_path, name):
    ds = slices_dataset().drop_vars(name)
    with pytest.raises(DataError) as err:
        validate(ds, SLICES)
    assert err.value.field == name
    assert "missing" in str(err.value)
    path = tmp_path / "broken.nc"
    ds.to_netcdf(path, engine="h5netcdf")
    with pytest.raises(DataError, match=name):
        load(path, SLICES)


def test_wrong_dims_units_and_type_are_named():
    ds = slices_dataset()
    bad = ds.assign(u=ds["u"].transpose("case", "y", "x_D", "z"))
    with pytest.raises(DataError) as err:
        validate(bad, SLICES)
    assert err.value.field == "u" and "dims" in err.value.expected
    bad = ds.copy()
    bad["u_background"].attrs["units"] = "km/h"
    with pytest.raises(DataError) as err:
        validate(bad, SLICES)
    assert err.value.field == "u_background.units"
    bad = ds.assign(u=ds["u"].astype(str))
    with pytest.raises(DataError, match="numeric"):
        validate(bad, SLICES)


def test_load_errors(tmp_path):
    with pytest.raises(DataError, match="existing"):
        load(tmp_path / "nope.nc")
    junk = tmp_path / "junk.nc"
    junk.write_text("not netcdf")
    with pytest.raises(DataError, match="NetCDF"):
        load(junk)
    plain = tmp_path / "plain.nc"
    xr.Dataset({"a": ("t", [1.0])}).to_netcdf(plain, engine="h5netcdf")
    with pytest.raises(DataError) as err:
        load(plain)
    assert err.value.field == "robustwf_schema"


def test_failed_write_leaves_no_file(tmp_path, monkeypatch):
    ds = slices_dataset()
    path = tmp_path / "out.nc"

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(OSError):
        save(ds, path)
    assert list(tmp_path.iterdir()) == []


def test_save_replaces_atomically(tmp_path):
    path = tmp_path / "out.nc"
    save(slices_dataset(1), path)
    save(slices_dataset(4), path)
    assert load(path).sizes["case"] == 4


def test_timeseries_and_farm_flow_schemas():
    ts = xr.Dataset({"power": (("time", "turbine"), np.ones((3, 2)))},
                    coords={"time": [0.0, 1.0, 2.0], "turbine": [0, 1]})
    ts = apply_schema(ts, TIMESERIES)
    validate(ts, TIMESERIES)
    assert ts["power"].attrs["units"] == "W"
    with pytest.raises(DataError) as err:
        validate(xr.Dataset(coords={"time": [0.0], "turbine": [0]}), TIMESERIES)
    assert err.value.field == "variables"
    flow = apply_schema(xr.Dataset({"u": (("y", "x"), np.ones((2, 3)))},
                                   coords={"x": [0.0, 1.0, 2.0], "y": [0.0, 1.0]}), FARM_FLOW)
    validate(flow, "farm_flow")
    with pytest.raises(DataError) as err:
        validate(flow.drop_vars("u"), FARM_FLOW)
    assert err.value.field == "u"
    with pytest.raises(DataError) as err:
        validate(flow, "nonsense")
    assert err.value.field == "schema"


def test_saved_file_has_the_usual_permissions(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        path = save(slices_dataset(1), tmp_path / "perm.nc")
    finally:
        os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o644
