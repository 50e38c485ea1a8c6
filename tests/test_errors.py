"""The check family of robustwf.errors: one conversion, explicit strictness, typed errors."""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.errors import (
    ConfigError,
    InputError,
    check_bounds,
    check_finite,
    check_positive,
    check_range,
)

BAD_NUMBERS = [np.nan, np.inf, -np.inf, [1.0, np.nan], True, np.array([True, False]), "ninety",
               None, [1.0, "a"], 1j]


@pytest.mark.parametrize("value", BAD_NUMBERS, ids=repr)
@pytest.mark.parametrize("check", [
    lambda v, **kw: check_finite("f", v, **kw),
    lambda v, **kw: check_range("f", v, -10.0, 10.0, **kw),
    lambda v, **kw: check_positive("f", v, **kw),
    lambda v, **kw: check_positive("f", v, allow_zero=True, **kw),
], ids=["finite", "range", "positive", "non-negative"])
def test_every_check_rejects_what_is_not_a_finite_number(check, value):
    with pytest.raises(InputError) as err:
        check(value)
    assert err.value.field == "f"
    with pytest.raises(ConfigError) as err:
        check(value, error=ConfigError)
    assert err.value.field == "f"


def test_checks_return_floats_for_scalars_and_arrays_otherwise():
    assert check_finite("f", 3) == 3.0 and isinstance(check_finite("f", 3), float)
    assert isinstance(check_positive("f", np.float32(2.5)), float)
    out = check_range("f", [0, 1, 2], 0, 2)
    assert isinstance(out, np.ndarray) and out.dtype == float
    np.testing.assert_array_equal(out, [0.0, 1.0, 2.0])
    assert check_positive("f", "1.5") == 1.5  # numeric text converts, as float() does


@pytest.mark.parametrize("closed, inside, outside", [
    ("both", [0.0, 0.5, 1.0], []),
    ("neither", [0.5], [0.0, 1.0]),
    ("left", [0.0, 0.5], [1.0]),
    ("right", [0.5, 1.0], [0.0]),
])
def test_range_ends_are_explicit(closed, inside, outside):
    for v in inside:
        assert check_range("f", v, 0.0, 1.0, closed=closed) == v
    for v in outside + [-0.1, 1.1]:
        with pytest.raises(InputError) as err:
            check_range("f", v, 0.0, 1.0, closed=closed)
        assert "values in" in err.value.expected
    with pytest.raises(InputError) as err:
        check_range("f", 0.5, 0.0, 1.0, closed="open")
    assert err.value.field == "closed"


def test_positive_says_whether_zero_is_allowed_and_names_the_unit():
    assert check_positive("d", 0.0, allow_zero=True) == 0.0
    with pytest.raises(InputError) as err:
        check_positive("d", 0.0, unit="m")
    assert err.value.expected == "a positive number [m]"
    with pytest.raises(InputError) as err:
        check_positive("d", -1e-12, allow_zero=True, unit="s")
    assert err.value.expected == "a non-negative number [s]"
    with pytest.raises(InputError) as err:
        check_positive("w", [1.0, 0.0])
    assert err.value.expected == "positive numbers"


def test_bounds_keep_their_signature_and_can_be_required_within_an_interval():
    assert check_bounds("b", (1, 2)) == (1.0, 2.0)
    for bad in [(2.0, 1.0), (1.0, 1.0), (np.nan, 1.0), (0.0, np.inf), 3.0, (1.0, 2.0, 3.0),
                (True, 2.0)]:
        with pytest.raises(InputError):
            check_bounds("b", bad)
    with pytest.raises(ConfigError) as err:
        check_bounds("case.controller.x", "ab", ConfigError)
    assert err.value.field == "case.controller.x"
    assert check_bounds("ti", (0.0, 1.0), within=(0.0, 1.0)) == (0.0, 1.0)
    with pytest.raises(InputError) as err:
        check_bounds("ti", (0.0, 1.0), within=(0.0, 1.0), closed="neither")
    assert err.value.expected == "finite bounds with low < high in (0.0, 1.0)"
    assert check_bounds("ti", (0.01, 0.5), within=(0.0, 1.0), closed="neither") == (0.01, 0.5)
    with pytest.raises(InputError):
        check_bounds("u", (-1.0, 20.0), within=(0.0, np.inf))
