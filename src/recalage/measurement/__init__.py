"""Test data: sensors and identified modes."""

from .modal_data import ModalData, Sensors

__all__ = ["ModalData", "Sensors"]
