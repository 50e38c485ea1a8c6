"""The disk cache (robustwf.cache) and the lut table kept in it (robustwf.control)."""

from __future__ import annotations

import logging
import sys

import numpy as np
import pytest

import robustwf.control as control
from robustwf.cache import CACHE_ENV, cache_dir, code_digest, entry_path
from robustwf.cases import load_case
from robustwf.control import ControllerSettings, cached_table, controller_table


@pytest.mark.parametrize("value", ["off", "0", "none", "", "OFF"])
def test_the_cache_is_off_when_the_variable_says_so(monkeypatch, value):
    monkeypatch.setenv(CACHE_ENV, value)
    assert cache_dir() is None
    assert entry_path("lut", "abc") is None


def test_the_cache_folder_follows_the_variable_then_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "here"))
    assert cache_dir() == tmp_path / "here"
    assert entry_path("lut", "abc") == tmp_path / "here" / "lut" / "abc.nc"
    monkeypatch.delenv(CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "robustwf"


def test_the_code_digest_changes_with_any_source_file(monkeypatch, tmp_path):
    pkg = tmp_path / "cachedigestpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code_digest.cache_clear()
    before = code_digest("cachedigestpkg")
    assert code_digest("cachedigestpkg") == before
    (pkg / "a.py").write_text("X = 2\n")
    code_digest.cache_clear()
    assert code_digest("cachedigestpkg") != before
    code_digest.cache_clear()
    sys.modules.pop("cachedigestpkg", None)


@pytest.fixture
def row3_lut(row3_spec, monkeypatch, tmp_path):
    """The row3 case's lut settings with the disk cache in ``tmp_path`` and an empty
    process cache."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(control, "_TABLES", {})
    case = load_case(row3_spec)
    return case, ControllerSettings.from_case(case, variant="lut")


def test_a_built_table_is_read_back_from_the_disk_cache_bit_for_bit(row3_lut, monkeypatch,
                                                                     tmp_path):
    case, settings = row3_lut
    built = controller_table(case, settings)
    entries = list((tmp_path / "lut").glob("*.nc"))
    assert len(entries) == 1
    # another process: nothing in memory, and building is not allowed
    monkeypatch.setattr(control, "_TABLES", {})

    def no_build(*args, **kwargs):
        raise AssertionError("the table was built again")

    monkeypatch.setattr("robustwf.lut.build_table", no_build)
    assert cached_table(case, settings) is not None
    monkeypatch.setattr(control, "_TABLES", {})
    read = controller_table(case, settings)
    np.testing.assert_array_equal(read.values, built.values)
    for axis in ("wind_direction", "wind_speed", "turbulence_intensity"):
        np.testing.assert_array_equal(getattr(read, axis), getattr(built, axis))


def test_other_inputs_or_other_code_miss_the_entry(row3_lut, monkeypatch, tmp_path):
    case, settings = row3_lut
    controller_table(case, settings)
    monkeypatch.setattr(control, "_TABLES", {})
    other = ControllerSettings.from_case(case, variant="lut", yaw_bounds=(-20.0, 20.0))
    assert cached_table(case, other) is None
    monkeypatch.setattr(control, "_TABLE_CODE", control._TABLE_CODE + ("robustwf.cache",))
    assert cached_table(case, settings) is None


def test_an_unreadable_entry_is_built_and_written_again(row3_lut, monkeypatch, tmp_path,
                                                        caplog):
    case, settings = row3_lut
    built = controller_table(case, settings)
    (entry,) = (tmp_path / "lut").glob("*.nc")
    entry.write_bytes(b"not a NetCDF file")
    monkeypatch.setattr(control, "_TABLES", {})
    with caplog.at_level(logging.WARNING, logger="robustwf.control"):
        again = controller_table(case, settings)
    assert "cannot be read" in caplog.text
    np.testing.assert_array_equal(again.values, built.values)
    monkeypatch.setattr(control, "_TABLES", {})
    assert cached_table(case, settings) is not None  # written again, readable


def test_a_cache_that_cannot_be_written_costs_only_the_next_build(row3_lut, monkeypatch,
                                                                  tmp_path, caplog):
    case, settings = row3_lut
    (tmp_path / "lut").write_text("a file where the folder should be")
    with caplog.at_level(logging.WARNING, logger="robustwf.control"):
        table = controller_table(case, settings)
    assert "could not be cached" in caplog.text
    assert table.values.shape[-1] == case.n_turbines
