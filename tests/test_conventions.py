"""Angle frames: wrapping, heading/yaw, compass, SOWFA standard and the paper's frame."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from robustwf import conventions as c


@given(st.floats(-1e6, 1e6))
def test_wraps_stay_in_range(a):
    assert 0.0 <= float(c.wrap_360(a)) < 360.0
    assert -180.0 <= float(c.wrap_180(a)) < 180.0


def test_tiny_negative_wraps_to_zero():
    assert float(c.wrap_360(-1e-14)) == 0.0


@given(st.floats(-89, 89), st.floats(0, 360))
def test_heading_and_yaw_are_inverse(yaw, wd):
    assert np.isclose(float(c.yaw_from_heading(c.heading_from_yaw(yaw, wd), wd)), yaw, atol=1e-9)


def test_compass_of_the_2019_controller():
    # the tutorial controller sent 270 - gamma: +20 deg became compass 250 deg
    assert float(c.compass_from_yaw(20.0)) == 250.0
    assert float(c.yaw_from_compass(250.0)) == 20.0


def test_sowfa_standard_frame_is_its_own_inverse():
    for a in (0.0, 90.0, 250.0, 270.0):
        assert np.isclose(float(c.compass_from_standard(c.standard_from_compass(a))), a)
    assert float(c.standard_from_compass(270.0)) == 0.0


def test_paper_frame():
    assert float(c.wind_direction_from_paper(10.0)) == 260.0
    assert float(c.paper_wind_direction(260.0)) == 10.0
    np.testing.assert_array_equal(c.yaw_from_paper_yaw([-9.6, 2.9]), [-9.6, 2.9])
