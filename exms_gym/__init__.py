"""exms_gym: the exergetic model of a series hybrid electric truck and its Gymnasium environment.

Importing the package registers ``ExergyHEV-v0`` with Gymnasium (idempotent).
"""

from exms_gym.config import ConfigError, VehicleConfig, load_vehicle_config

__all__ = ["ConfigError", "VehicleConfig", "load_vehicle_config", "ENV_ID"]
__version__ = "0.1.0"

#: the registered environment id
ENV_ID = "ExergyHEV-v0"
#: steps of the default mission (``munson-slope``), the registered ``max_episode_steps``
DEFAULT_MISSION_STEPS = 1800


def _register() -> None:
    import gymnasium

    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="exms_gym.env:ExergyHEVEnv",
        vector_entry_point="exms_gym.vector_env:ExergyHEVVectorEnv",
        max_episode_steps=DEFAULT_MISSION_STEPS,
    )


_register()
