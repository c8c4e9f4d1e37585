"""recalage: validation and updating of finite-element models with the constitutive relation error.

The public API, importable from the top level:

- :class:`Model`, :class:`ModelBuilder`, :class:`ParameterSpec`: affine finite-element models
  K(k) = sum_q theta_q(k) K_q (likewise M) and how to build them (:mod:`recalage.model`);
- :class:`ModalData`, :class:`Sensors`: measured modes and channels (:mod:`recalage.measurement`);
- :class:`CREProblem`, :class:`CRESettings`, :class:`CREResult`, :class:`CostResult`: the CRE of a
  model against a test, its indicators, cost and exact gradient (:mod:`recalage.cre`);
- :func:`update`, :class:`UpdateSettings`, :class:`UpdateResult`: the paper's loop (sensor check,
  localisation, correction; :mod:`recalage.updating`);
- :func:`reduce`, :class:`ReducedCREProblem`, :class:`AdaptiveBasis`: reduced bases for large
  models (:mod:`recalage.reduction`);
- :func:`load_study`, :func:`load_example`: a study file, a bundled example;
- :class:`InputError`, :class:`ModelError`: the errors recalage raises on purpose.

Examples
--------
>>> import recalage
>>> ex = recalage.load_example("beam")
>>> problem = recalage.CREProblem(ex.model, ex.data, recalage.CRESettings())
>>> round(problem.evaluate(n_model_modes=0).xi_T, 3)
0.708
>>> history = recalage.update(problem, recalage.UpdateSettings(xi_0=0.2))
>>> history.stop_reason, round(history.final.xi_T, 3)
('converged', 0.079)
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

from .errors import InputError, ModelError, RecalageError  # noqa: F401

#: public name -> module it lives in (imported on first use: ``import recalage`` stays light)
_EXPORTS = {
    "Model": "recalage.model", "ModelBuilder": "recalage.model", "ParameterSpec": "recalage.model",
    "Parameter": "recalage.model",
    "ModalData": "recalage.measurement", "Sensors": "recalage.measurement",
    "CREProblem": "recalage.cre", "CRESettings": "recalage.cre", "CREResult": "recalage.cre",
    "CostResult": "recalage.cre",
    "update": "recalage.updating", "UpdateSettings": "recalage.updating", "UpdateResult": "recalage.updating",
    "reduce": "recalage.reduction", "ReducedCREProblem": "recalage.reduction", "AdaptiveBasis": "recalage.reduction",
    "load_study": "recalage.study", "load_example": "recalage.examples.registry",
}

__all__ = sorted(_EXPORTS) + ["InputError", "ModelError", "RecalageError", "__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'recalage' has no attribute {name!r}")


def __dir__():
    return __all__
