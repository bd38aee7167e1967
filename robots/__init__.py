"""Robot descriptions and loaders.

>>> import robots
>>> robots.available()
['pantograph', 'solo12']
>>> robot = robots.load("pantograph", root="planar")

``robots.load`` also takes a robot another package publishes under the entry-point group
``cursorial.robots`` and the path of a description file (``my_dog.toml``, written by ``cursorial
robots describe``; :mod:`robots.description_file`).

A :class:`~robots.robot.Robot` holds the Pinocchio model, the MuJoCo scene, the feet (in
:data:`LEG_ORDER`: FL, FR, HL, HR), the actuation (tau = B(q) u, :class:`robots.actuation.Actuation`)
with its limits, the root kind (:mod:`robots.roots`), a standing pose and the state map between the
two engines (:mod:`robots.conventions`).
"""

from robots.description import LEG_ORDER
from robots.errors import CursorialError, RobotError
from robots.loader import load
from robots.registry import available, register
from robots.robot import Robot

__all__ = ["LEG_ORDER", "CursorialError", "Robot", "RobotError", "available", "load", "register"]
