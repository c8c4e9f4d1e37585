"""Bundled examples, addressed as ``example:NAME`` on the command line."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Callable

from ..errors import InputError
from ..measurement.modal_data import ModalData
from ..model.model import Model


@dataclass(frozen=True)
class Example:
    """A bundled model, with its test data and what was planted when the data are synthetic.

    Attributes
    ----------
    name : str
    description : str
    model : Model
        The model to validate (its parameter values are the initial ones).
    data : ModalData or None
    reference : dict
        Parameter values of the structure that produced the data (synthetic examples).
    planted : dict
        ``{"defective_sensors": [...], "parameters": {...}}`` for synthetic data.
    update : UpdateSettings or None
    measured : FRFData or None
        FRF examples: every measured line, before the selection ``data`` holds (what ``recalage
        example export`` writes, with ``[frequencies] select = "auto"`` choosing ``data``'s lines).
    """

    name: str
    description: str
    model: Model
    data: ModalData | None = None
    reference: dict = field(default_factory=dict)
    planted: dict = field(default_factory=dict)
    update: object = None
    measured: object = None


def _beam_reference() -> Example:
    from .beam import beam_reference

    return Example("beam-reference", "the paper's cantilever beam, reference structure (180 DOF)", beam_reference())


def beam_case(case: str = "paper") -> Example:
    """The beam example: ``"paper"`` (+10% in group 7, sensor 10 gain 1.5) or ``"remark"`` (+30%, 2.5%)."""
    from .beam import E_REF, RHO_REF, beam_initial
    from .beam_data import beam_measurements

    if case == "paper":
        err, gain, noise = 0.10, 1.5, {}
    elif case == "remark":
        # 0.5 % of each reading: a 2.5 % gain is then 5 noise deviations of its own channel in
        # every mode (with 1 % of each mode's peak it is 0.03-2.5, below any rule: docs/sensors.md)
        err, gain, noise = 0.30, 1.025, {"noise": 0.005, "noise_model": "reading"}
    else:
        raise InputError(f"unknown beam case '{case}', expected 'paper' or 'remark'")
    model = beam_initial(err)
    data = beam_measurements(bad_gain=gain, **noise)
    ref = {f"E_{g}": E_REF for g in range(1, 10)} | {f"rho_{g}": RHO_REF for g in range(1, 10)}
    planted = {"defective_sensors": ["10"], "sensor_gain": {"10": gain},
               "parameters": {"E_7": E_REF, "rho_7": RHO_REF}}
    desc = f"the paper's beam, {case} case: +{err:.0%} stiffness in group 7, sensor 10 gain {gain}"
    from ..updating.loop import UpdateSettings

    # the library's defaults: the loop stops at the noise floor (xi_0 = "auto")
    return Example("beam" if case == "paper" else "beam-remark", desc, model, data, ref, planted,
                   UpdateSettings())


def _beam_frf() -> Example:
    from .beam_frf import beam_frf_case

    return beam_frf_case()


EXAMPLES: dict[str, Callable[[], Example]] = {
    "beam-reference": _beam_reference,
    "beam": lambda: beam_case("paper"),
    "beam-remark": lambda: beam_case("remark"),
    "beam-frf": lambda: _beam_frf(),
}


def register(name: str, factory: Callable[[], Example]) -> None:
    """Add an example (used by optional example modules)."""
    EXAMPLES[name] = factory


def load_example(name: str) -> Example:
    """The bundled example ``name`` (without the ``example:`` prefix)."""
    _load_optional()
    if name not in EXAMPLES:
        near = difflib.get_close_matches(name, list(EXAMPLES), n=3)
        raise InputError(f"unknown example '{name}'" + (f"; did you mean {', '.join(near)}?" if near else "")
                         + f" (available: {', '.join(sorted(EXAMPLES))})")
    return EXAMPLES[name]()


def _load_optional() -> None:
    try:  # the SYLDA-like example registers itself when present
        from . import sylda  # noqa: F401
    except ImportError:
        pass
