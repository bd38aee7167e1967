"""Robot descriptions and loaders.

>>> import robots
>>> robots.available()
['pantograph', 'solo12']
>>> robot = robots.load("pantograph", root="planar")

A :class:`~robots.robot.Robot` holds the Pinocchio model, the MuJoCo scene, the feet (FL, FR, HL,
HR), the actuation (tau = B(q) u) with its limits, a standing pose and the state map between the two
engines (:mod:`robots.conventions`).
"""

from robots.errors import CursorialError, RobotError
from robots.loader import load
from robots.registry import available, register
from robots.robot import Robot

__all__ = ["CursorialError", "Robot", "RobotError", "available", "load", "register"]
