"""Model layer: frozen affine models, parameters and the builder."""

from .builder import ModelBuilder, ParameterSpec
from .model import ElementTable, Model, Piece, ThetaValues
from .parameters import Parameter, Term

__all__ = ["ElementTable", "Model", "ModelBuilder", "Parameter", "ParameterSpec", "Piece", "Term", "ThetaValues"]
