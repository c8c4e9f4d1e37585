"""Study files and the command line: xi_0 = "auto" and the standard deviations a test .npz carries."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from recalage.cli.commands import _xi_0_arg
from recalage.errors import InputError
from recalage.study import export_example, load_study


def test_npz_std_is_carried_and_xi_0_auto(tmp_path):
    export_example("beam", tmp_path / "ex")
    p = tmp_path / "ex" / "test.npz"
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    sd = 0.01 * np.abs(arrays["shapes"]).max(axis=0)[None, :] * np.ones((arrays["shapes"].shape[0], 1))
    np.savez(p, std=sd, **arrays)
    st = load_study(tmp_path / "ex" / "study.toml")
    assert st.update.xi_0 == "auto"
    np.testing.assert_allclose(st.data.std, sd)
    np.savez(p, std=sd[:3], **arrays)
    with pytest.raises(InputError, match="std"):
        load_study(tmp_path / "ex" / "study.toml")


def test_bad_xi_0_in_a_study_names_the_key(tmp_path):
    export_example("beam", tmp_path / "ex")
    f = tmp_path / "ex" / "study.toml"
    f.write_text(f.read_text().replace('xi_0 = "auto"', 'xi_0 = "floor"'))
    with pytest.raises(InputError, match="xi_0"):
        load_study(f)


def test_cli_xi_0_argument():
    assert _xi_0_arg("auto") == "auto" and _xi_0_arg("0.2") == 0.2
    for bad in ("floor", "-1", "nan", "inf"):
        with pytest.raises(argparse.ArgumentTypeError):
            _xi_0_arg(bad)
