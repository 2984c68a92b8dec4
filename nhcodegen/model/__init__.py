"""The user's description of a robot and of its kinematic controller."""

from nhcodegen.model.controller import ErrorChain, KinematicController
from nhcodegen.model.robot import Coordinates, Robot

__all__ = ["Coordinates", "ErrorChain", "KinematicController", "Robot"]
