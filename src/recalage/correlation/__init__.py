"""Test-analysis correlation: MAC, auto-MAC, mode pairing, Delta f, subspace MAC for close modes."""

from .correlate import Correlation, correlate, shapes_at_sensors
from .mac import auto_mac, delta_f_percent, mac_matrix
from .pairing import Pairing, pair_modes
from .subspace import SubspaceMatch, close_groups, subspace_mac

__all__ = [
    "Correlation", "Pairing", "SubspaceMatch", "auto_mac", "close_groups", "correlate", "delta_f_percent",
    "mac_matrix", "pair_modes", "shapes_at_sensors", "subspace_mac",
]
