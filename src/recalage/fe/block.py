"""A block of elements of one kind, before DOF numbering.

Element routines (beams, springs, masses, shells) return an :class:`ElementBlock`: node ids, the
layout of the element DOFs, and the element matrices split into named pieces that add up to the
element's stiffness and mass. The model builder numbers the DOFs and groups the pieces by
substructure; a parameter then scales whole pieces (the affine form K = sum theta_q K_q).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, check_array


@dataclass(frozen=True)
class ElementBlock:
    """Elements of one kind with their matrices split into pieces.

    Attributes
    ----------
    kind : str
        Element kind, e.g. ``"beam2d"``, ``"frame"``, ``"spring"``, ``"mass"``, ``"quad4"``.
    element_ids : ndarray, shape (n_elem,)
        User element identifiers.
    nodes : ndarray, shape (n_elem, n_nodes_e)
        Node ids of each element.
    dof_node : ndarray, shape (n_dof_e,)
        Local node (column of ``nodes``) of each element DOF.
    dof_comp : ndarray, shape (n_dof_e,)
        Component 0..5 (T1..R3) of each element DOF.
    k : dict of str to ndarray, shape (n_elem, n_dof_e, n_dof_e)
        Stiffness pieces [N/m, N, N m]; their sum is the element stiffness.
    m : dict of str to ndarray, shape (n_elem, n_dof_e, n_dof_e)
        Mass pieces [kg, kg m, kg m^2]; their sum is the element mass.
    group : ndarray of str, shape (n_elem,)
        Substructure label of each element.
    properties : dict of str to ndarray, shape (n_elem,)
        Reference values the pieces were computed with (e.g. ``"E"``, ``"rho"``), so that a
        physical parameter maps onto a factor on the pieces.
    """

    kind: str
    element_ids: np.ndarray
    nodes: np.ndarray
    dof_node: np.ndarray
    dof_comp: np.ndarray
    k: dict
    m: dict
    group: np.ndarray
    properties: dict = field(default_factory=dict)

    def __post_init__(self):
        ids = check_array(f"{self.kind}.element_ids", self.element_ids, (None,), "iu")
        n = ids.shape[0]
        nodes = check_array(f"{self.kind}.nodes", self.nodes, (n, None), "iu")
        dn = check_array(f"{self.kind}.dof_node", self.dof_node, (None,), "iu")
        nd = dn.shape[0]
        dc = check_array(f"{self.kind}.dof_comp", self.dof_comp, (nd,), "iu")
        if nd and (dn.max() >= nodes.shape[1] or dc.max() > 5 or dc.min() < 0):
            raise InputError(f"{self.kind}: dof_node/dof_comp out of range")
        for name, mats in list(self.k.items()) + list(self.m.items()):
            check_array(f"{self.kind}.{name}", mats, (n, nd, nd), "f")
        grp = np.asarray(self.group)
        if grp.shape == ():
            grp = np.full(n, str(grp), dtype=object)
        if grp.shape != (n,):
            raise InputError(f"array '{self.kind}.group' has shape {grp.shape}, expected ({n},)")
        object.__setattr__(self, "element_ids", ids.astype(np.int64))
        object.__setattr__(self, "nodes", nodes.astype(np.int64))
        object.__setattr__(self, "dof_node", dn.astype(np.int64))
        object.__setattr__(self, "dof_comp", dc.astype(np.int64))
        object.__setattr__(self, "group", grp.astype(object))

    @property
    def n_elem(self) -> int:
        return int(self.element_ids.shape[0])
