"""Updating: defective sensors, localisation, correction, the loop."""

from .correct import Correction, correct
from .localise import Localisation, localise
from .loop import Iteration, UpdateResult, UpdateSettings, update
from .sensors import SensorAction, SensorReport, SensorScores, check_sensors, score_sensors

__all__ = ["Correction", "Iteration", "Localisation", "SensorAction", "SensorReport", "SensorScores",
           "UpdateResult", "UpdateSettings", "check_sensors", "correct", "localise", "score_sensors", "update"]
