"""The simulated world (the truth side): corridor physics, social-force pedestrians,
the differential-drive robot, sensors and scenarios. See ``world.World``."""

from sim.world.robot import DiffDriveRobot, RobotConfig
from sim.world.scenario import PedestrianSpec, ScenarioConfig, load_scenario, sample_pedestrians
from sim.world.sensors import DetectionConfig, LidarConfig, OdometryConfig
from sim.world.social_force import SocialForceConfig, social_force_on_agents
from sim.world.world import Truth, World, WorldConfig

__all__ = [
    "DetectionConfig",
    "DiffDriveRobot",
    "LidarConfig",
    "OdometryConfig",
    "PedestrianSpec",
    "RobotConfig",
    "ScenarioConfig",
    "SocialForceConfig",
    "Truth",
    "World",
    "WorldConfig",
    "load_scenario",
    "sample_pedestrians",
    "social_force_on_agents",
]
