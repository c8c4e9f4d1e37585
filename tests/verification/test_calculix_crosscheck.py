"""Shell frequencies against CalculiX S8R on the same geometry (benchmarks/calculix_compare.py).

Skipped where ``ccx`` is not installed (Debian package calculix-ccx).
"""

import dataclasses
import importlib.util
import pathlib
import shutil
import sys

import numpy as np
import pytest

needs_ccx = pytest.mark.skipif(shutil.which("ccx") is None,
                               reason="CalculiX (ccx) is not on PATH: apt-get install -y calculix-ccx")

_PATH = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "calculix_compare.py"


def _load():
    if "calculix_compare" not in sys.modules:
        spec = importlib.util.spec_from_file_location("calculix_compare", _PATH)
        mod = importlib.util.module_from_spec(spec)
        sys.modules["calculix_compare"] = mod  # dataclasses look their module up
        spec.loader.exec_module(mod)
    return sys.modules["calculix_compare"]


@pytest.fixture(scope="module")
def cc():
    return _load()


def test_calculix_eigenvalue_table_is_parsed(cc):
    mod = cc
    text = ("\n     E I G E N V A L U E   O U T P U T\n\n MODE NO    EIGENVALUE                       FREQUENCY   \n"
            "                                    REAL PART            IMAGINARY PART\n"
            "                          (RAD/TIME)      (CYCLES/TIME     (RAD/TIME)\n\n"
            "      1   0.6987136E+01   0.2643319E+01   0.4206968E+00   0.0000000E+00\n"
            "      2   0.4166218E+02   0.6454624E+01   0.1027290E+01   0.0000000E+00\n\n"
            "     P A R T I C I P A T I O N   F A C T O R S\n")
    np.testing.assert_allclose(mod.parse_frequencies(text), [0.4206968, 1.027290])


@needs_ccx
def test_cantilever_plate_agrees_with_calculix(cc, tmp_path):
    ours, theirs = cc.compare("plate", str(tmp_path))
    np.testing.assert_allclose(ours, theirs, rtol=0.01)


@needs_ccx
def test_clamped_free_cone_agrees_with_calculix(cc, tmp_path):
    # coarse CalculiX mesh to keep the test short; the difference is mostly its discretisation
    case = dataclasses.replace(cc.CASES["cone"], ours=(12, 72), ccx=(8, 36), n_modes=6)
    ours = cc.recalage_frequencies(case)
    theirs = cc.calculix_frequencies(case, str(tmp_path / "cone"))
    np.testing.assert_allclose(ours, theirs[:6], rtol=0.02)
