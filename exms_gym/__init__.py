"""exms_gym: the exergetic model of a series hybrid electric truck and its Gymnasium environment.

Importing the package registers ``ExergyHEV-v0`` with Gymnasium (idempotent).
"""

from exms_gym.config import ConfigError, VehicleConfig, load_vehicle_config

__all__ = ["ConfigError", "VehicleConfig", "load_vehicle_config"]
__version__ = "0.1.0"
