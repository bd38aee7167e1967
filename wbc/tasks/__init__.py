"""Cost terms of the whole-body QP, one file each (see :class:`~wbc.tasks.base.Task`).

:data:`TASKS` is the list a QP builds its tasks from (``WbcConfig.tasks``), in this order; a task
that uses existing terms is one new file here and one line in it.
"""

from wbc.tasks.base import Residual, Task, ca_repeat3
from wbc.tasks.contact_force import ContactForceTask
from wbc.tasks.posture import PostureTask
from wbc.tasks.regularisation import RegularisationTask
from wbc.tasks.stance_foot import StanceFootTask
from wbc.tasks.swing_foot import SwingFootTask
from wbc.tasks.trunk import TrunkGains, TrunkTask, rotation_error_sx

TASKS: tuple[type[Task], ...] = (
    TrunkTask,
    SwingFootTask,
    ContactForceTask,
    PostureTask,
    RegularisationTask,
    StanceFootTask,
)

__all__ = [
    "TASKS",
    "ContactForceTask",
    "PostureTask",
    "RegularisationTask",
    "Residual",
    "StanceFootTask",
    "SwingFootTask",
    "Task",
    "TrunkGains",
    "TrunkTask",
    "ca_repeat3",
    "rotation_error_sx",
]
