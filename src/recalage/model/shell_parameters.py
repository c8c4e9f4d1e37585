"""Updating parameters of shell sections: moduli, Poisson ratios, thicknesses, densities.

A shell element's stiffness is a sum of pieces, each linear in one entry of the section's A, B, D
or S matrix (``"membrane:A11"``, ``"bending:D12"``, ...; see :mod:`recalage.fe.shell`), plus the
drilling penalty (proportional to A66). A physical parameter p (E1, E2, G12, a thickness...) acts on
a piece through the coefficient ``theta = C_ab(p) / C_ab(p_ref)``, which is exact, so that
K(p) = sum theta(p) K_piece reproduces the element stiffness computed at p. The Jacobian
d theta / dp is computed by complex-step differentiation of the section function (exact to
round-off).

A spec's parameters act jointly on the pieces it selects; two specs acting on the same pieces
multiply their factors, which is right only when their effects are multiplicative (e.g. a
thickness-free modulus spec and a modulus-free thickness spec of an isotropic plate). Put
parameters that interact (E1, E2, nu12 of one material) in one spec.

The model builder accepts these specs next to :class:`~recalage.model.builder.ParameterSpec`:
``ModelBuilder.build([..., OrthotropicParameterSpec(...)])``.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ..errors import InputError
from ..fe.materials import SHEAR_FACTOR, OrthotropicMaterial, Ply, laminate_matrices
from ..fe.shell import ENTRIES_2, ENTRIES_3, FAMILIES, entry_value, piece_entry
from .parameters import Parameter, Term

#: mass piece of the shell elements -> section mass term
MASS_TERMS = {"translation": "rho_t", "rotation": "rho_i", "offset": "rho_s"}
ALL_FAMILIES = ("membrane", "coupling", "bending", "shear", "drill", "mass")
#: element kinds whose pieces shell parameters act on (besides kinds starting with "shell"); the
#: Nastran reader labels its blocks by card name
SHELL_KINDS = {"CQUAD4", "CTRIA3", "CQUADR", "CTRIAR"}


def _is_shell_piece(kind: str, pname: str) -> bool:
    if kind.startswith("shell") or kind.upper() in SHELL_KINDS:
        return True
    return piece_entry(pname) is not None  # "membrane:A11", ... exist only on shells
_STEP = 1e-30


def _piece_quantity(pname: str) -> tuple[str, str | None, str | None]:
    """(family, matrix, entry) of a shell piece name; matrix/entry None for a family piece."""
    if pname in MASS_TERMS:
        return "mass", MASS_TERMS[pname], None
    if pname == "drill":
        return "drill", "A", "66"
    pe = piece_entry(pname)
    if pe is not None:
        return pname.split(":", 1)[0], pe[0], pe[1]
    if pname in FAMILIES:
        return pname, FAMILIES[pname], None
    raise InputError(f"shell piece '{pname}' is not one the shell parameters know")


@dataclass(frozen=True)
class ShellParameterSpec:
    """Parameters acting on the shell pieces of a substructure through a section function.

    Attributes
    ----------
    substructure : str
    section : callable
        ``section(values: dict) -> dict`` with keys "A", "B", "D" (3, 3), "S" (2, 2), "rho_t",
        "rho_i", "rho_s", as :func:`recalage.fe.materials.laminate_matrices` returns (the mass
        terms include any non-structural mass). Must accept complex values.
    reference : mapping of str to float
        Values of every key the function reads; the section at these values must be the one the
        elements were computed with (checked against the element properties).
    free : tuple of str
        Keys that become model parameters.
    names : mapping of str to str, optional
        Parameter name of each free key; default ``"<key>_<substructure>"`` (+ ``"_<tag>"``).
    tag : str
        Suffix of the default names (e.g. ``"m"`` for a membrane-only spec).
    acts_on : tuple of str
        Piece families: "membrane", "coupling", "bending", "shear", "drill", "mass".
    lower, upper : mapping of str to float, optional
        Bounds per key; default reference / 10 and reference * 10 (for a positive value).
    units : mapping of str to str, optional
    """

    substructure: str
    section: Callable
    reference: Mapping
    free: tuple
    names: Mapping | None = None
    tag: str = ""
    acts_on: tuple = ALL_FAMILIES
    lower: Mapping | None = None
    upper: Mapping | None = None
    units: Mapping | None = None

    def __post_init__(self):
        free = (self.free,) if isinstance(self.free, str) else tuple(self.free)
        object.__setattr__(self, "free", free)
        if not free:
            raise InputError(f"shell parameters of '{self.substructure}': no free key")
        for k in free:
            if k not in self.reference:
                near = difflib.get_close_matches(k, list(self.reference), n=3)
                raise InputError(f"shell parameters of '{self.substructure}': free key '{k}' has no reference value"
                                 + (f"; did you mean {near}?" if near else ""))
        acts = (self.acts_on,) if isinstance(self.acts_on, str) else tuple(self.acts_on)
        for a in acts:
            if a not in ALL_FAMILIES:
                raise InputError(f"shell parameters of '{self.substructure}': acts_on '{a}' is not one of "
                                 f"{ALL_FAMILIES}")
        object.__setattr__(self, "acts_on", acts)

    # ----------------------------------------------------------------- names and values
    def parameter_names(self) -> list[str]:
        names = dict(self.names or {})
        suffix = f"_{self.tag}" if self.tag else ""
        return [names.get(k, f"{k}_{self.substructure}{suffix}") for k in self.free]

    def _values(self, v) -> dict:
        vals = dict(self.reference)
        for k, x in zip(self.free, v):
            vals[k] = x
        return vals

    def quantities(self, v) -> dict:
        """Section quantities at free values ``v`` (real or complex), as the section function gives."""
        return self.section(self._values(v))

    # ----------------------------------------------------------------- builder hook
    def make_terms(self, subs, k_pieces, m_pieces, offset: int, props: dict | None = None):
        """Parameters and Terms for :meth:`recalage.model.builder.ModelBuilder.build`.

        Parameters
        ----------
        subs : tuple of str
            Substructure names of the model.
        k_pieces, m_pieces : tuple of Piece
        offset : int
            Index of this spec's first parameter in the model.
        props : dict, optional
            ``(substructure index, property) -> list of arrays`` of element properties, to check
            that the reference section is the one the elements were computed with.

        Returns
        -------
        (list of Parameter, list of Term)
        """
        if self.substructure not in subs:
            near = difflib.get_close_matches(self.substructure, list(subs), n=3)
            raise InputError(f"shell parameters: unknown substructure '{self.substructure}'"
                             + (f"; did you mean {near}?" if near else ""))
        s = subs.index(self.substructure)
        ref_v = np.array([float(self.reference[k]) for k in self.free])
        ref = self.quantities(ref_v)
        self._check_reference(ref, s, props)
        params = []
        names = self.parameter_names()
        units = dict(self.units or {})
        for k, name, v in zip(self.free, names, ref_v):
            lo = (self.lower or {}).get(k, v / 10 if v > 0 else v * 10 - 1)
            hi = (self.upper or {}).get(k, v * 10 if v > 0 else v / 10 + 1)
            params.append(Parameter(name, float(v), float(lo), float(hi), "property", self.substructure,
                                    units.get(k, "")))
        pidx = np.arange(offset, offset + len(self.free))
        terms = []
        for matrix, pieces in (("K", k_pieces), ("M", m_pieces)):
            sel, quant = [], []
            for q, p in enumerate(pieces):
                _, kind, pname = p.name.split("/", 2) if p.name.count("/") >= 2 else ("", "", p.name)
                if p.substructure != s or not _is_shell_piece(kind, pname):
                    continue
                fam, mat, ent = _piece_quantity(pname)
                if fam not in self.acts_on:
                    continue
                sel.append(q)
                quant.append((fam, mat, ent))
            if not sel:
                continue
            self._check_zeros(ref, ref_v)
            self._check_families(ref, ref_v, quant)
            terms.append(Term(matrix, np.asarray(sel), pidx, ref_v, np.ones(len(pidx)),
                              function=_SectionFactors(self, quant, ref)))
        if not terms:
            raise InputError(f"shell parameters {names}: substructure '{self.substructure}' has no shell piece "
                             f"of the families {self.acts_on}")
        return params, terms

    def _check_reference(self, ref: dict, s: int, props: dict | None):
        if props is None:
            return
        sA, sD = np.abs(ref["A"]).max(), np.abs(ref["D"]).max()
        scale = {"A": sA, "B": np.sqrt(sA * sD), "D": sD, "S": np.abs(ref["S"]).max()}
        checks = [(f"{m}{name}", ref[m][r, c], scale[m]) for m in ("A", "B", "D") for r, c, name in ENTRIES_3]
        checks += [(f"S{name}", ref["S"][r, c], scale["S"]) for r, c, name in ENTRIES_2]
        ms = np.sqrt(abs(ref["rho_t"] * ref["rho_i"]))
        checks += [("rho_t", ref["rho_t"], abs(ref["rho_t"])), ("rho_i", ref["rho_i"], abs(ref["rho_i"])),
                   ("rho_s", ref["rho_s"], ms)]
        for key, val, sc in checks:
            arrs = props.get((s, key))
            if not arrs:
                continue
            vals = np.concatenate([np.asarray(a, float) for a in arrs])
            val = float(np.real(val))
            if np.any(np.abs(vals - val) > 1e-9 * max(float(sc), 1e-300)):
                raise InputError(f"shell parameters of '{self.substructure}': the reference section gives {key} = "
                                 f"{val:.6g} but the elements were computed with {vals.min():.6g}..{vals.max():.6g}")

    def _check_families(self, ref: dict, ref_v: np.ndarray, quant: list):
        """A family piece (split="groups") scales as a whole: every entry must change by one factor."""
        fams = {(fam, mat) for fam, mat, ent in quant if ent is None and fam != "mass"}
        if not fams:
            return
        rng = np.random.default_rng(1)
        for trial in range(2):
            pert = self.quantities(ref_v * (1 + 0.2 * rng.uniform(-1, 1, ref_v.shape)))
            for fam, mat in fams:
                r0, r1 = np.asarray(ref[mat], float), np.real(np.asarray(pert[mat]))
                live = np.abs(r0) > 1e-13 * np.abs(r0).max()
                ratios = r1[live] / r0[live]
                if np.ptp(ratios) > 1e-9 * np.abs(ratios).max():
                    raise InputError(f"shell parameters {self.parameter_names()} of '{self.substructure}': the "
                                     f"{fam} entries do not scale together, so a single '{fam}' piece cannot "
                                     "follow them; build the elements with split='entries'")

    def _check_zeros(self, ref: dict, ref_v: np.ndarray):
        """Entries that are zero at the reference carry no piece: they must stay zero."""
        rng = np.random.default_rng(0)
        pert = self.quantities(ref_v * (1 + 0.2 * rng.uniform(-1, 1, ref_v.shape)))
        for m, table in (("A", ENTRIES_3), ("B", ENTRIES_3), ("D", ENTRIES_3), ("S", ENTRIES_2)):
            sc = np.abs(ref[m]).max() if m != "B" else np.sqrt(np.abs(ref["A"]).max() * np.abs(ref["D"]).max())
            for r, c, name in table:
                if abs(ref[m][r, c]) <= 1e-13 * sc and abs(pert[m][r, c]) > 1e-9 * sc:
                    raise InputError(f"shell parameters of '{self.substructure}': {m}{name} is zero at the reference "
                                     "but not at other parameter values, so no piece carries it; change the "
                                     "reference so that it is non-zero")


class _SectionFactors:
    """``function(values) -> (factors, jacobian)`` of a shell Term (complex step)."""

    def __init__(self, spec: ShellParameterSpec, quant: list, ref: dict):
        self.spec = spec
        self.quant = quant
        self.ref = ref
        self.ref_vals = np.array([self._pick(ref, q) for q in quant], dtype=float)
        for (fam, mat, ent), rv in zip(quant, self.ref_vals):
            if rv == 0:
                raise InputError(f"shell parameters of '{spec.substructure}': piece {fam} {mat}{ent or ''} "
                                 "has a zero reference value")

    @staticmethod
    def _pick(d: dict, q):
        fam, mat, ent = q
        if fam == "mass":
            return d[mat]
        if ent is None:  # a family piece (split="groups"): its largest entry
            M = np.asarray(d[mat])
            return M.flat[int(np.argmax(np.abs(np.real(M))))]
        return entry_value(d, mat, ent)

    def __call__(self, v: np.ndarray):
        v = np.asarray(v, dtype=float)
        q0 = self.spec.quantities(v)
        f = np.array([np.real(self._pick(q0, q)) for q in self.quant]) / self.ref_vals
        J = np.empty((len(self.quant), v.shape[0]))
        for i in range(v.shape[0]):
            vc = v.astype(complex)
            h = _STEP * max(abs(v[i]), 1e-300)
            vc[i] += 1j * h
            qc = self.spec.quantities(vc)
            J[:, i] = np.array([np.imag(self._pick(qc, q)) for q in self.quant]) / h / self.ref_vals
        return f, J


# ---------------------------------------------------------------------------- convenient specs
def _laminate_function(plies, z0, nsm, shear_factor, bending_ratio=1.0):
    def section(values: dict) -> dict:
        m = laminate_matrices(plies, z0=z0, shear_factor=shear_factor, values=values)
        m["D"] = m["D"] * bending_ratio
        m["rho_t"] = m["rho_t"] + values.get("nsm", nsm)
        return m
    return section


@dataclass(frozen=True)
class OrthotropicParameterSpec:
    """Orthotropic (MAT8) or laminate (PCOMP) moduli, density and thickness as parameters.

    The keys are the properties of the first ply's material: ``"E1", "E2", "nu12", "G12", "G1z",
    "G2z", "rho"`` (every ply's value is scaled by ``value / first ply's value``, so a laminate of
    one material is updated as a whole), and ``"t"`` (every ply thickness scaled by t / t_total:
    membrane ~ t, bending ~ t^3) and ``"nsm"``.

    Attributes
    ----------
    substructure : str
    plies : tuple of Ply
        The section's plies (one ply for MAT8 + PSHELL), bottom to top.
    free : tuple of str
        Keys that become parameters, e.g. ``("E1", "E2", "G12")``.
    acts_on : tuple of str
        Piece families (see :class:`ShellParameterSpec`); e.g. ``("membrane",)`` and, in a second
        spec with another ``tag``, ``("bending",)`` to update the moduli separately.
    tag : str
        Suffix of the parameter names ``"<key>_<substructure>_<tag>"``.
    names, lower, upper : mapping, optional
    z0, nsm, shear_factor, bending_ratio
        As :func:`recalage.fe.materials.laminate_section` / ``orthotropic_section``.
    """

    substructure: str
    plies: tuple
    free: tuple = ("E1", "E2", "G12")
    acts_on: tuple = ALL_FAMILIES
    tag: str = ""
    names: Mapping | None = None
    lower: Mapping | None = None
    upper: Mapping | None = None
    z0: float | None = None
    nsm: float = 0.0
    shear_factor: float = SHEAR_FACTOR
    bending_ratio: float = 1.0
    _spec: ShellParameterSpec = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        plies = (self.plies,) if isinstance(self.plies, Ply) else tuple(self.plies)
        if not plies or not all(isinstance(p, Ply) for p in plies):
            raise InputError(f"shell parameters of '{self.substructure}': plies must be a sequence of Ply")
        object.__setattr__(self, "plies", plies)
        m0: OrthotropicMaterial = plies[0].material
        ref = {k: getattr(m0, k) for k in ("E1", "E2", "nu12", "G12", "G1z", "G2z", "rho")}
        ref["t"] = sum(p.thickness for p in plies)
        ref["nsm"] = self.nsm
        units = {"E1": "Pa", "E2": "Pa", "G12": "Pa", "G1z": "Pa", "G2z": "Pa", "rho": "kg/m^3", "t": "m",
                 "nsm": "kg/m^2", "nu12": ""}
        spec = ShellParameterSpec(self.substructure, _laminate_function(plies, self.z0, self.nsm, self.shear_factor,
                                                                        self.bending_ratio),
                                  ref, tuple(self.free), self.names, self.tag, self.acts_on, self.lower, self.upper,
                                  units)
        object.__setattr__(self, "_spec", spec)

    def parameter_names(self) -> list[str]:
        return self._spec.parameter_names()

    def make_terms(self, subs, k_pieces, m_pieces, offset: int, props: dict | None = None):
        """See :meth:`ShellParameterSpec.make_terms`."""
        return self._spec.make_terms(subs, k_pieces, m_pieces, offset, props)


def orthotropic_parameters(substructure: str, E1: float, E2: float, nu12: float, G12: float, G1z: float,
                           G2z: float, rho: float, t: float, angle: float = 0.0, **kwargs) -> OrthotropicParameterSpec:
    """:class:`OrthotropicParameterSpec` of a single-layer orthotropic section (MAT8 + PSHELL).

    The arguments are those of :func:`recalage.fe.materials.orthotropic_section`; ``kwargs`` go to
    the spec (``free``, ``acts_on``, ``tag``, ``nsm``, ...).
    """
    mat = OrthotropicMaterial(E1, E2, nu12, G12, G1z, G2z, rho)
    return OrthotropicParameterSpec(substructure, (Ply(mat, t, angle),), **kwargs)


def isotropic_parameters(substructure: str, E: float, nu: float, rho: float, t: float, *, nsm: float = 0.0,
                         free=("E", "t"), acts_on=ALL_FAMILIES, tag: str = "", names=None, lower=None, upper=None,
                         shear_factor: float = SHEAR_FACTOR) -> ShellParameterSpec:
    """Parameters of an isotropic shell section (MAT1 + PSHELL): keys "E", "nu", "rho", "t", "nsm".

    A thickness acts on membrane, shear, drill and translational mass pieces as t, on bending and
    rotary inertia as t^3; E on every stiffness piece.
    """
    def section(values: dict) -> dict:
        E_, nu_, t_ = values["E"], values["nu"], values["t"]
        G_ = E_ / (2 * (1 + nu_))
        unit = OrthotropicMaterial.isotropic(1.0, 0.3, 1.0)  # scaled to the values below (nu = 0 allowed)
        m = laminate_matrices([Ply(unit, 1.0)], shear_factor=shear_factor,
                              values={"E1": E_, "E2": E_, "nu12": nu_, "G12": G_, "G1z": G_, "G2z": G_,
                                      "rho": values["rho"], "t": t_})
        for k in ("A", "D"):
            m[k][0, 2] = m[k][2, 0] = m[k][1, 2] = m[k][2, 1] = 0
        m["B"] = 0 * m["B"]
        m["rho_s"] = 0 * m["rho_s"]
        m["rho_t"] = m["rho_t"] + values["nsm"]
        return m

    ref = {"E": E, "nu": nu, "rho": rho, "t": t, "nsm": nsm}
    units = {"E": "Pa", "nu": "", "rho": "kg/m^3", "t": "m", "nsm": "kg/m^2"}
    return ShellParameterSpec(substructure, section, ref, tuple((free,) if isinstance(free, str) else free), names, tag,
                              acts_on, lower, upper, units)
