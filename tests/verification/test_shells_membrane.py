"""In-plane (membrane) behaviour: NAFEMS FV32 tapered membrane, drilling stiffness."""

import numpy as np
import pytest

from recalage.fe import modes
from recalage.fe import shell_meshes as sm
from recalage.fe.materials import isotropic_section
from recalage.model import ModelBuilder

SEC = isotropic_section(200e9, 0.3, 8000, 0.05)
FV32 = np.array([44.623, 130.03, 162.70, 246.05, 379.90, 391.44])


def fv32(n1, n2, **kw):
    mesh = sm.tapered_plate(10.0, 5.0, 1.0, n1, n2)
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, SEC, "membrane", split="groups", **kw))
    b.fix(mesh.nodes_where(i=0))  # root clamped
    b.fix(mesh.node_ids, (2, 3, 4))  # plane stress: no out-of-plane motion
    m = b.build(())
    return modes(m.stiffness(), m.mass(), 6, dense=False).frequencies_hz  # sparse path: few BLAS threads


@pytest.mark.parametrize("kw", [dict(), dict(membrane="bbar")], ids=["allman", "bbar"])
def test_fv32_tapered_membrane(kw):
    np.testing.assert_allclose(fv32(32, 16, **kw), FV32, rtol=0.01)


def test_fv32_converges_with_the_mesh():
    coarse, fine = fv32(8, 4), fv32(16, 8)
    e_c, e_f = np.abs(coarse / FV32 - 1), np.abs(fine / FV32 - 1)
    assert np.all(e_f <= e_c + 1e-4) and e_f.max() < 0.5 * e_c.max()


def test_small_drilling_factor_does_not_stiffen_the_membrane():
    # the penalty ties theta_z to the in-plane rotation; at the default factor it changes the
    # in-plane frequencies by less than 0.1%, while a factor of 1 (k_d = A66) stiffens them visibly
    base = fv32(16, 8, drilling=1e-6)
    np.testing.assert_allclose(fv32(16, 8), base, rtol=1e-3)
    assert np.max(fv32(16, 8, drilling=1.0) / base) > 1.002
