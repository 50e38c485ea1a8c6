"""The formulation object, the parameter-set view, the deficit combination and the naming of the
compiled kernels (:mod:`robustwf.wake.formulation`, :mod:`robustwf.wake.kernel`)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from robustwf.errors import ConfigError
from robustwf.wake import combination, kernel, registry
from robustwf.wake import turbulence as _t
from robustwf.wake.models import Bastankhah2016, FlorisGauss, FormulationModel, get_model
from robustwf.wake.params import PARAMETER_SETS, WakeParams, parameter_set

B16 = registry.get_formulation("bastankhah2016")
FG = registry.get_formulation("floris-gauss")


def test_parameter_sets_view_is_the_formulations_sets():
    assert list(PARAMETER_SETS) == registry.names()
    assert len(PARAMETER_SETS) == len(registry.names())
    for name in registry.names():
        assert PARAMETER_SETS[name] == registry.get_formulation(name).parameter_sets
    assert "jensen" not in PARAMETER_SETS
    with pytest.raises(KeyError):
        PARAMETER_SETS["jensen"]
    assert parameter_set("bastankhah2016", "paper") is B16.parameter_sets["paper"]
    with pytest.raises(ConfigError) as err:
        parameter_set("jensen", "paper")
    assert err.value.field == "model"
    with pytest.raises(ConfigError) as err:
        parameter_set("floris-gauss", "paper")
    assert err.value.field == "params"


def test_formulation_is_frozen_and_validated():
    with pytest.raises(AttributeError):
        B16.name = "other"
    with pytest.raises(TypeError):
        B16.parameter_sets["new"] = B16.defaults
    with pytest.raises(ConfigError) as err:
        replace(B16, default_set="nope")
    assert err.value.field == "bastankhah2016.default_set"
    with pytest.raises(ConfigError) as err:
        replace(B16, bounds={"gamma": (0.0, 1.0)})
    assert err.value.field == "bastankhah2016.bounds"
    with pytest.raises(ConfigError) as err:
        replace(B16, parameter_sets={"paper": {"alpha": 1.0}})
    assert err.value.field == "bastankhah2016.parameter_sets.paper"
    with pytest.raises(ConfigError) as err:
        replace(B16, ti_range=-1.0)
    assert err.value.field == "bastankhah2016.ti_range"
    with pytest.raises(ConfigError) as err:
        replace(B16.pieces, label="has space")
    assert err.value.field == "pieces.label"
    assert hash(B16) == hash(replace(B16))


def test_calibration_bounds_scale_the_metre_parameters():
    assert FG.bounds_per_metre == {"ad"}
    assert FG.calibration_bounds(100.0)["ad"] == (-100.0, 100.0)
    assert FG.calibration_bounds(100.0)["alpha"] == FG.bounds["alpha"]
    assert B16.calibration_bounds(100.0) == dict(B16.bounds)


def test_models_hold_their_formulation():
    assert Bastankhah2016().formulation is B16
    sos = Bastankhah2016(ti_combination="sum-of-squares").formulation
    assert sos.pieces.combine_ti is _t.combine_sum_of_squares
    assert sos.pieces.label == "bastankhah2016.ti_combination=sum-of-squares"
    assert Bastankhah2016(ti_range=8.0).formulation.ti_range == 8.0
    assert Bastankhah2016(ti_range=8.0).formulation.pieces == B16.pieces  # a run-time argument
    assert FlorisGauss().formulation is FG and FlorisGauss().ti_range == 15.0
    generic = FormulationModel("floris-gauss", "floris_v4")
    assert generic.formulation is FG and generic.params == FlorisGauss().params
    np.testing.assert_array_equal(generic.param_vector(), FlorisGauss().param_vector())
    assert get_model(generic) is generic
    with pytest.raises(ConfigError) as err:
        FormulationModel(FG, "paper")
    assert err.value.field == "params"


def test_kernels_are_named_by_pieces_and_sources():
    sweep = kernel.make_sweep(B16.pieces)
    name = sweep.py_func.__qualname__
    assert name.startswith("sweep_bastankhah2016_")
    sos = kernel.make_sweep(B16.variant(ti_combination="sum-of-squares").pieces)
    assert sos.py_func.__qualname__.startswith("sweep_bastankhah2016_ti_combination_sum_of_")
    # the same label with another piece is another kernel, under another name
    other = replace(B16.pieces, combine_ti=_t.combine_sum_of_squares)
    assert kernel.make_sweep(other).py_func.__qualname__ not in (name,)
    assert kernel.make_sample(B16.pieces).py_func.__qualname__.startswith("sample_bastankhah2016_")


@pytest.mark.parametrize("deficits", [[0.0], [1.5], [0.3, 1.2, 0.0, 2.5]])
def test_katic_combination_is_the_root_sum_of_squares(deficits):
    total = 0.0
    for v in deficits:
        total = combination.add_square(total, v)
    assert combination.root_of_sum(total) == pytest.approx(math.sqrt(sum(v * v for v in deficits)),
                                                          rel=1e-15)
    np.testing.assert_array_equal(combination.add_square(np.zeros(3), np.array([1.0, 2.0, 3.0])),
                                  [1.0, 4.0, 9.0])


def test_wake_params_order_is_the_kernel_order():
    """The formulation modules index the parameter vector by these positions."""
    from robustwf.wake.formulations import bastankhah2016, floris_gauss

    names = [f for f in WakeParams.__dataclass_fields__]
    for module in (bastankhah2016, floris_gauss):
        idx = [module._ALPHA, module._BETA, module._KA, module._KB, module._AD, module._BD,
               module._TI_C, module._TI_A, module._TI_I, module._TI_D]
        assert [names[i] for i in idx] == ["alpha", "beta", "ka", "kb", "ad", "bd",
                                           "ti_constant", "ti_ai", "ti_initial",
                                           "ti_downstream"]


def test_an_edited_piece_module_changes_the_kernel_name(tmp_path, monkeypatch):
    """The on-disk cache name of a kernel includes a digest of the sources of the modules its
    pieces come from, so that an edited formulation is compiled again, not loaded stale."""
    import importlib
    import sys

    module = tmp_path / "rwf_digest_probe.py"
    module.write_text("def piece():\n    return 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    probe = importlib.import_module("rwf_digest_probe")
    try:
        before = kernel._source_digest(("rwf_digest_probe",))
        assert kernel._source_digest(("rwf_digest_probe",)) == before
        module.write_text("def piece():\n    return 2.0\n")
        kernel._source_digest.cache_clear()
        after = kernel._source_digest(("rwf_digest_probe",))
        assert after != before
        assert kernel._source_digest(()) != after  # the module's source is part of it
    finally:
        kernel._source_digest.cache_clear()
        sys.modules.pop(probe.__name__, None)
