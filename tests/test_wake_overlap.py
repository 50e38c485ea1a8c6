"""The rotor-wake overlap fraction that weights the added turbulence of bastankhah2016."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from robustwf.wake.deficit import wake_overlap_fraction


def test_limits():
    assert wake_overlap_fraction(0.0, 63.0, 200.0) == 1.0
    assert wake_overlap_fraction(300.0, 63.0, 200.0) == 0.0
    # a wake smaller than the rotor, centred: its area over the rotor's
    assert np.isclose(wake_overlap_fraction(0.0, 63.0, 30.0), (30.0 / 63.0) ** 2)


def test_matches_a_grid_estimate_of_the_area():
    r1, r2 = 63.0, 90.0
    g = np.linspace(-r1, r1, 801)
    y, z = np.meshgrid(g, g)
    disk = y**2 + z**2 <= r1**2
    for d in (0.0, 40.0, 100.0, 140.0):
        inside = disk & ((y - d) ** 2 + z**2 <= r2**2)
        assert abs(inside.sum() / disk.sum() - wake_overlap_fraction(d, r1, r2)) < 5e-3


@given(st.floats(0.0, 400.0), st.floats(10.0, 100.0), st.floats(10.0, 300.0))
def test_bounded_and_continuous(d, r1, r2):
    f = wake_overlap_fraction(d, r1, r2)
    assert 0.0 <= f <= 1.0
    assert abs(wake_overlap_fraction(d + 1e-6, r1, r2) - f) < 1e-4


def test_concentric_equal_circles_stay_at_one():
    # a wake centre a denormal away from the hub of an equal rotor: rounding gave 1 + 2e-16
    assert wake_overlap_fraction(5e-324, 50.0, 50.0) == 1.0
    assert wake_overlap_fraction(1e-12, 63.0, 63.0) <= 1.0
