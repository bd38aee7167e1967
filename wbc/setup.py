"""What the whole-body QP's tasks and constraints are built from: one :class:`QpSetup` per QP."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from robots.robot import Robot
from wbc.layout import Layout

if TYPE_CHECKING:
    from wbc.qp import WbcConfig


@dataclass(frozen=True, eq=False)
class QpSetup:
    """The robot, the configuration and what :class:`~wbc.qp.WholeBodyQP` derived from them, read by
    each task's and constraint's ``from_setup``."""

    robot: Robot
    config: WbcConfig
    layout: Layout
    #: variable scales D, x = D x_hat: 1 for accelerations, m g (N) for forces, the largest actuator
    #: limit (N or N m) for commands
    scales: np.ndarray
    #: the robot's weight m g (N)
    weight_n: float
    #: friction coefficient of the pyramid (inscribed in the cone when ``config.inscribe_pyramid``)
    friction: float
    #: (nf, 3) bool: world directions in which a foot can never move (zero Jacobian rows)
    fixed_directions: np.ndarray
    #: whether the four stance feet's Jacobian can lose rank (legs without abduction)
    rank_deficient: bool
    #: rails hold the trunk's y, roll and yaw
    planar: bool
