"""The estimators' settings objects: validated once, frozen, built from a case's mapping with
unknown keys rejected by name, and the same estimator whether given as an object or keywords."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robustwf.cases import load_case
from robustwf.errors import ConfigError, InputError
from robustwf.estimation import (
    BatchEstimator,
    BatchSettings,
    UKFEstimator,
    UKFSettings,
    WindDirectionSettings,
    make_estimator,
)

SMALL = {"name": "c", "farm": {"x": [0.0, 630.0], "y": [0.0, 0.0]}}


def test_settings_are_frozen_normalised_and_hashable():
    s = UKFSettings(power_std_W=np.array([1.0e5, 2.0e5]), initial_state=np.array([8, 0.06, 270]))
    assert s.power_std_W == (1.0e5, 2.0e5)
    assert s.initial_state == (8.0, 0.06, 270.0)
    assert all(isinstance(v, float) for v in s.initial_state)
    assert s == UKFSettings(power_std_W=[1.0e5, 2.0e5], initial_state=(8.0, 0.06, 270.0))
    assert hash(s) == hash(UKFSettings(power_std_W=(1.0e5, 2.0e5),
                                       initial_state=(8.0, 0.06, 270.0)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.power_std_W = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("cls, changes, field", [
    (UKFSettings, {"power_std_W": [1.0, -1.0]}, "power_std_W"),
    (UKFSettings, {"power_std_W": np.ones((2, 2))}, "power_std_W"),
    (UKFSettings, {"random_walk_per_sqrt_s": (0.1, -1e-3, 0.1)}, "random_walk_per_sqrt_s"),
    (UKFSettings, {"initial_state": (8.0, math.nan, 270.0)}, "initial_state"),
    (UKFSettings, {"max_std": (1.0, 0.1)}, "max_std"),
    (UKFSettings, {"max_gated_fraction": 1.5}, "max_gated_fraction"),
    (UKFSettings, {"gate_sigma": 0.0}, "gate_sigma"),
    (UKFSettings, {"fault_memory_samples": 0.5}, "fault_memory_samples"),
    (UKFSettings, {"direction_from_powers": "yes"}, "direction_from_powers"),
    (UKFSettings, {"average_samples": 2.5}, "window_samples"),
    (BatchSettings, {"wind_speed_bounds": (-1.0, 10.0)}, "wind_speed_bounds"),
    (BatchSettings, {"ti_bounds": (0.0, 1.5)}, "ti_bounds"),
    (BatchSettings, {"max_nfev": 0}, "max_nfev"),
    (BatchSettings, {"direction_step_deg": 6.0}, "direction_step_deg"),
    (BatchSettings, {"prior_direction_std_deg": 0.0}, "prior_direction_std_deg"),
    (WindDirectionSettings, {"max_consecutive_rejections": 0}, "max_consecutive_rejections"),
    (WindDirectionSettings, {"random_walk_deg_per_sqrt_s": -0.1}, "random_walk_deg_per_sqrt_s"),
    (WindDirectionSettings, {"innovation_gate_sigma": -1.0}, "innovation_gate_sigma"),
])
def test_bad_values_name_the_field(cls, changes, field):
    with pytest.raises(InputError) as info:
        cls(**changes)
    assert info.value.field == field


def test_refit_interval_may_be_infinite_but_not_negative():
    assert BatchSettings(refit_interval_s=math.inf).refit_interval_s == math.inf
    with pytest.raises(InputError) as info:
        BatchSettings(refit_interval_s=-1.0)
    assert info.value.field == "refit_interval_s"


def test_from_mapping_rejects_unknown_keys_naming_them():
    with pytest.raises(ConfigError) as info:
        UKFSettings.from_mapping({"power_std": 1.0, "gate": 2.0, "alpha": 0.5},
                                 "case.estimator.ukf", ConfigError)
    assert info.value.field == "case.estimator.ukf"
    assert info.value.received == ["gate", "power_std"]
    with pytest.raises(ConfigError) as info:
        UKFSettings.from_mapping({"power_std_W": -1.0}, "case.estimator.ukf", ConfigError)
    assert info.value.field == "case.estimator.ukf.power_std_W"
    assert UKFSettings.from_mapping(None) == UKFSettings()


def test_case_section_errors_name_the_case_key():
    bad_key = load_case({**SMALL, "estimator": {"batch": {"window": 10.0}}})
    with pytest.raises(ConfigError) as info:
        make_estimator("batch", bad_key)
    assert info.value.field == "case.estimator.batch" and info.value.received == ["window"]
    bad_value = load_case({**SMALL, "estimator": {"batch": {"relative_step": 1.0}}})
    with pytest.raises(ConfigError) as info:
        make_estimator("batch", bad_value)
    assert info.value.field == "case.estimator.batch.relative_step"
    section = load_case({**SMALL, "estimator": {"batch": {"window_samples": 20}}})
    est = make_estimator("batch", section, refit_interval_s=5.0)
    assert (est.window_s, est.window_samples) == (None, 20)
    assert est.settings.refit_interval_s == 5.0


def test_replace_and_resolve_check_names_and_types():
    s = UKFSettings()
    assert s.replace(power_std_W=5.0e4).power_std_W == 5.0e4
    with pytest.raises(InputError) as info:
        s.replace("estimator.ukf", power=1.0)
    assert info.value.field == "estimator.ukf" and info.value.received == ["power"]
    with pytest.raises(InputError) as info:
        UKFSettings.resolve(BatchSettings(), {}, "estimator.ukf")
    assert info.value.field == "settings"


def test_case_dependent_settings_are_checked_against_the_case(case):
    with pytest.raises(InputError) as info:
        UKFEstimator(case, power_std_W=(1.0, 2.0))
    assert info.value.field == "power_std_W"
    with pytest.raises(InputError) as info:
        BatchEstimator(case, weights=2.0)
    assert info.value.field == "weights"
    assert UKFEstimator(case, weights=2.0).weights.tolist() == [2.0] * 9


def test_settings_object_and_keywords_give_the_same_estimator(case):
    from robustwf.estimation import synthetic_series

    t = np.arange(20.0)
    ds = synthetic_series(case, t, 8.2, 0.07, 271.0, rng=np.random.default_rng(5))
    settings = UKFSettings(power_std_W=5.0e4, gate_sigma=3.0)
    by_object = UKFEstimator(case, settings)
    by_keywords = UKFEstimator(case, power_std_W=5.0e4, gate_sigma=3.0)
    by_both = UKFEstimator(case, UKFSettings(power_std_W=5.0e4), gate_sigma=3.0)
    assert by_object.settings == by_keywords.settings == by_both.settings == settings
    for k in range(t.size):
        args = (float(t[k]), ds["power"].values[k], np.zeros(9))
        kw = {"wind_directions_deg": ds["wind_direction"].values[k]}
        a, b, c = (e.update(*args, **kw) for e in (by_object, by_keywords, by_both))
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_array_equal(a.mean, c.mean)
    np.testing.assert_array_equal(a.covariance, b.covariance)
