"""Settings of the modified constitutive relation error."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError, check_number
from ..fe.linalg import SOLVERS

#: Accepted ranges (docs/study-file.md, "Accepted ranges"). Outside them one term of the functional
#: falls below double-precision round-off of the other (the data weight c = r/(1-r) times the norm
#: scale, the split gamma/(1-gamma)), and the CRE loses its meaning before it becomes NaN.
R_RANGE = (1e-6, 1 - 1e-6)
GAMMA_RANGE = (1e-6, 1 - 1e-6)
NORM_SCALE_RANGE = (1e-12, 1e12)
NOISE_LEVEL_RANGE = (1e-6, 1.0)

NORMS = ("kinetic", "stiffness", "identity", "user")
NORM_MASSES = ("uniform", "tributary", "condensed")
FORMS = ("saddle", "schur")


@dataclass(frozen=True)
class CRESettings:
    """Choices that define the functional (docs/method.md).

    Attributes
    ----------
    r : float
        Confidence in the measured shapes, 0 < r < 1; c = r / (1 - r) weighs the data term.
    gamma : float
        Split between the strain and kinetic parts of the CRE, 0 < gamma < 1.
    norm : {"kinetic", "stiffness", "identity", "user"}
        Measurement norm G. Kinetic energy ``w_j^2 M_s``; condensed stiffness
        ``(Pi K^-1 Pi^T)^-1``; identity (times ``norm_scale``); or a user matrix.
    norm_mass : {"uniform", "tributary", "condensed"}
        Sensor mass M_s of the kinetic norm. The structure's mass in each measured direction shared
        equally among the sensors of that direction; the lumped mass of the nodes nearest each
        sensor; or the mass statically condensed on the sensors (Guyan).
    norm_scale : float
        Multiplies G (only the product c G matters). Default 0.1: with the kinetic norm and
        r = 0.5 it won detection, localisation and identification on the beam at 0.5, 1 and 3 %
        noise (docs/measurement-norm.md).
    form : {"saddle", "schur"}
        Linear system of each mode: the symmetric 2n saddle-point system or the n x n Schur
        complement on U.
    solver : {"auto", "pardiso", "superlu", "dense"}
        Factorisation ("auto": dense or SuperLU on small systems, PARDISO on large ones when installed).
    r_force : float
        Confidence in the measured force amplitudes of FRF data, 0 < r_force < 1 (forced
        vibration only; c_F = r_force / (1 - r_force) weighs the force term).
    damping_weight : float, optional
        a_C, the weight of the dissipation (Drucker) part of the CRE of a damped model (default
        gamma: a dissipation law is trusted like the elastic one).
    noise_level : float, optional
        Noise-aware weight, the expected standard deviation of the shape noise as a fraction of
        each mode's largest sensor amplitude. G is then multiplied by (0.01 / noise_level)^2, so
        the data weight follows 1/sigma^2 and equals the plain kinetic norm at 1 % noise
        (docs/measurement-norm.md).
    """

    r: float = 0.5
    gamma: float = 0.5
    norm: str = "kinetic"
    norm_mass: str = "uniform"
    norm_scale: float = 0.1
    form: str = "saddle"
    solver: str = "auto"
    noise_level: float | None = None
    r_force: float = 0.5
    damping_weight: float | None = None

    def __post_init__(self):
        why = "a weight beyond it puts one term of the CRE below round-off"
        check_number("r", self.r, *R_RANGE, why=why)
        check_number("gamma", self.gamma, *GAMMA_RANGE, why=why)
        if self.norm not in NORMS:
            raise InputError(f"setting 'norm' must be one of {NORMS}, got {self.norm!r}")
        if self.norm_mass not in NORM_MASSES:
            raise InputError(f"setting 'norm_mass' must be one of {NORM_MASSES}, got {self.norm_mass!r}")
        if not 0 < self.r_force < 1:
            raise InputError(f"setting 'r_force' must be in (0, 1), got {self.r_force}")
        if self.damping_weight is not None and not 0 < self.damping_weight < 1:
            raise InputError(f"setting 'damping_weight' must be in (0, 1), got {self.damping_weight}")
        check_number("norm_scale", self.norm_scale, *NORM_SCALE_RANGE, why=why)
        if self.noise_level is not None:
            check_number("noise_level", self.noise_level, *NOISE_LEVEL_RANGE,
                         why="a fraction of each mode's largest amplitude")
        if self.form not in FORMS:
            raise InputError(f"setting 'form' must be one of {FORMS}, got {self.form!r}")
        if self.solver not in SOLVERS:
            raise InputError(f"setting 'solver' must be one of {SOLVERS}, got {self.solver!r}")

    @property
    def scale(self) -> float:
        """The factor on G: norm_scale, times (0.01 / noise_level)^2 when a noise level is given."""
        return self.norm_scale * (1.0 if self.noise_level is None else (0.01 / self.noise_level) ** 2)

    @property
    def c(self) -> float:
        """Data weight c = r / (1 - r)."""
        return self.r / (1 - self.r)
