"""The two embodiments. Each module builds its model, names its joints and sites, and defines its
controller, keypoints, camera and part of the action. See `duet_envs.action` for the full layout."""

from duet_envs.robots.robot import Robot
from duet_envs.robots import g1, vega1

ROBOTS = {"g1": g1.G1, "vega1": vega1.VEGA1}

__all__ = ["Robot", "ROBOTS", "g1", "vega1"]
