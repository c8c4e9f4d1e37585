"""Simply supported (shear-diaphragm) thin cylinder against Flügge theory (fe-verification.md).

R = 0.25 m, L = 1 m, h = 2 mm, E = 210 GPa, nu = 0.3, rho = 7850 kg/m^3. Faceted with flat shells;
the circumferential mesh governs the error (second order in the facet angle).
"""

import numpy as np
import pytest

from recalage.fe import modes
from recalage.fe import shell_meshes as sm
from recalage.fe.materials import isotropic_section
from recalage.model import ModelBuilder

SEC = isotropic_section(210e9, 0.3, 7850, 0.002)
FLUGGE = {(1, 4): 169.59, (1, 5): 207.88, (1, 3): 210.32, (1, 6): 285.61, (2, 5): 356.70, (2, 6): 361.55,
          (1, 7): 385.98, (1, 2): 389.96}


def cylinder_modes(n_axial, n_circ, **kw):
    """Frequencies by (m axial half-waves, n circumferential waves), each the mean of its pair."""
    mesh = sm.cylinder(0.25, 1.0, n_axial, n_circ)
    b = ModelBuilder()
    b.add_nodes(mesh.node_ids, mesh.coords)
    b.add_block(sm.mesh_block(mesh, SEC, "cylinder", split="groups", **kw))
    ends = np.concatenate([mesh.nodes_where(i=0), mesh.nodes_where(i=-1)])
    b.fix(ends, (0, 1))  # radial and tangential displacements zero; axial free (one rigid mode)
    model = b.build(())
    md = modes(model.stiffness(), model.mass(), 2 * len(FLUGGE) + 1)
    f = md.frequencies_hz
    assert f[0] < 1.0 and f[1] > 100.0  # the axial rigid-body translation
    nod = model.dofmap.nodal(md.shapes[:, 1:])
    xyz = model.dofmap.coords
    th, z = np.arctan2(xyz[:, 1], xyz[:, 0]), xyz[:, 2]
    ur = nod[:, 0] * np.cos(th)[:, None] + nod[:, 1] * np.sin(th)[:, None]
    found: dict = {}
    for k in range(ur.shape[1]):
        scores = {(m, n): np.hypot(ur[:, k] @ (np.cos(n * th) * np.sin(m * np.pi * z)),
                                   ur[:, k] @ (np.sin(n * th) * np.sin(m * np.pi * z)))
                  for m in (1, 2, 3) for n in range(10)}
        found.setdefault(max(scores, key=scores.get), []).append(f[k + 1])
    return {key: float(np.mean(v)) for key, v in found.items()}


@pytest.mark.slow
@pytest.mark.parametrize("n_axial, n_circ, kw", [(24, 160, {}), (20, 128, dict(bending="dkq"))],
                         ids=["mitc4", "dkq"])
def test_simply_supported_cylinder_matches_flugge(n_axial, n_circ, kw):
    got = cylinder_modes(n_axial, n_circ, **kw)
    for key, ref in FLUGGE.items():
        assert key in got, f"mode {key} not found among {sorted(got)}"
        assert got[key] == pytest.approx(ref, rel=0.01), key
