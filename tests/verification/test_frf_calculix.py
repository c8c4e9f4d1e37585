"""recalage's direct FRF against CalculiX's *STEADY STATE DYNAMICS on the same Nastran shell deck
(benchmarks/ccx_frf.py; docs/frf.md, "CalculiX cross-check").

The meshes differ (flat MITC4 against S8R expanded into solids: ~1 % in frequency), so the test
compares what a mesh difference leaves comparable: the resonance frequencies, the FRF at each
side's own resonance (magnitude, phase) and the FRF between the first resonances. Skipped where
``ccx`` is not installed (Debian package calculix-ccx).
"""

import pathlib
import shutil
import sys

import numpy as np
import pytest

_BENCH = pathlib.Path(__file__).resolve().parents[2] / "benchmarks"
if str(_BENCH) not in sys.path:
    sys.path.insert(0, str(_BENCH))

import ccx_frf  # noqa: E402

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None,
                               reason="CalculiX (ccx) is not on PATH: apt-get install -y calculix-ccx")


def test_steady_state_output_is_parsed():
    text = ("\n displacements (vx,vy,vz) for set OUT and time  0.5000000E+01\n\n"
            "        54 -1.7E-16  6.2E-16 -1.762375E-03\n        60 0. 0. 2.0E-03\n\n"
            " displacements (vx,vy,vz) for set OUT and time  0.5000000E+01\n\n"
            "        54 -3.9E-17  1.5E-16 -4.943134E-04\n        60 0. 0. 1.0E-04\n")
    f, h = ccx_frf.parse_ssd(text, [54, 60])
    np.testing.assert_allclose(f, [5.0])
    np.testing.assert_allclose(h[:, 0], [-1.762375e-3 - 4.943134e-4j, 2e-3 + 1e-4j])


@needs_ccx
@pytest.mark.parametrize("damping", ["structural", "rayleigh"])
def test_direct_frf_agrees_with_calculix_steady_state(tmp_path, damping):
    c = ccx_frf.compare(str(tmp_path / damping), damping=damping, ns=12, nt=8, n_modes=30, band=(2.0, 60.0))
    assert c.modes_ccx.size >= 3
    np.testing.assert_allclose(c.modes_ours, c.modes_ccx, rtol=0.02)       # 0.1-0.8 % measured (16 x 10)
    big = np.abs(c.peak_ccx) > 1e-2 * np.abs(c.peak_ccx).max(axis=0)        # grids off the nodal lines
    ratio = c.peak_ours[big] / c.peak_ccx[big]
    assert np.all(np.abs(np.abs(ratio) - 1) < 0.05)                         # 0.1-1.8 % measured
    assert np.all(np.abs(np.angle(ratio, deg=True)) < 2.0)                  # < 0.1 deg measured
    # between the first two resonances, away from anti-resonances (measured: 0.02-4.9 %)
    i = c.between[0]
    assert np.all(np.abs(np.abs(c.h_ours[:, i] / c.h_ccx[:, i]) - 1) < 0.08)
