"""Atomic writes: a failed write leaves no partial file and keeps the old one."""

import numpy as np
import pytest
import xarray as xr

from robustwf.io import atomic_path, write_bytes, write_netcdf


def test_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = write_bytes(tmp_path / "a.bin", b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("disk full")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_netcdf_round_trip(tmp_path):
    ds = xr.Dataset({"u": (("x",), np.arange(3.0), {"units": "m/s"})})
    path = write_netcdf(ds, tmp_path / "sub" / "u.nc")
    with xr.open_dataset(path, engine="h5netcdf") as back:
        xr.testing.assert_identical(back.load(), ds)


def test_missing_folder_is_an_error_when_asked(tmp_path):
    with pytest.raises(FileNotFoundError):
        write_bytes_no_parents = tmp_path / "gone" / "x.nc"
        write_netcdf(xr.Dataset(), write_bytes_no_parents, make_parents=False)
