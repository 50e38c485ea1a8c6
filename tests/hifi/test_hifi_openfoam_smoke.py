"""One tiny OpenFOAM case end to end (skipped where OpenFOAM is not installed).

Runs the ``smoke`` set (a very coarse single turbine at 20 deg yaw and its background, 40
iterations on one rank, a few seconds) and checks the dataset it writes.
"""

from __future__ import annotations

import numpy as np
import pytest

from robustwf.hifi.foam import openfoam_available

pytestmark = [
    pytest.mark.openfoam,
    pytest.mark.skipif(not openfoam_available(),
                       reason="OpenFOAM not installed (simpleFoam/blockMesh/topoSet on PATH and "
                              "$WM_PROJECT_DIR/etc, default /usr/share/openfoam; Debian: "
                              "apt-get install -y openfoam)"),
]


def test_smoke_case_end_to_end(tmp_path):
    from robustwf.hifi.openfoam import SOURCE, SingleCase, _smoke_settings, generate_slices
    from robustwf.hifi.schema import SLICES, load

    out = tmp_path / "smoke.nc"
    generate_slices([SingleCase(20.0, 0.0, 0.06)], out, tmp_path / "runs",
                    _smoke_settings(1), set_name="smoke")
    ds = load(out, SLICES)
    assert ds.attrs["source"] == SOURCE
    assert "not LES" in ds.attrs["source"]
    assert ds["u"].dtype == np.float32
    hub = ds.sel(z=90.0, method="nearest").isel(case=0)
    deficit = (hub["u_background"] - hub["u"]).values
    assert deficit.max() > 0.5  # a wake
    y = ds["y"].values
    for row in np.clip(deficit, 0.0, None):
        centre = float((y * row).sum() / row.sum())
        assert centre < 0.0  # positive yaw deflects the wake to -y (surrogate sign)
    assert not any(p.name.startswith("processor") for p in (tmp_path / "runs").rglob("*"))
