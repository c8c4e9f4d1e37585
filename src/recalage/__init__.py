"""recalage: validation and updating of finite-element models with the constitutive relation error."""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import InputError, ModelError, RecalageError  # noqa: F401
