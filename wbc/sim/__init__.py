"""The MuJoCo simulation: the harness and everything between the plant and the controller.

* :mod:`wbc.sim.harness` -- 0.5 ms physics, 1 kHz control, the log (:class:`Simulation`);
* :mod:`wbc.sim.plant` and :mod:`wbc.sim.sensors` -- what the actuators deliver and what the
  controller measures; :mod:`wbc.sim.contacts` -- foot contacts and forces in MuJoCo;
* :mod:`wbc.sim.disturbances` -- pushes, payloads, terrain, degraded sensing and actuation;
* :mod:`wbc.sim.run` -- one closed-loop run from a request (``cursorial sim``);
  :mod:`wbc.sim.report` -- its summary, plots and video;
* :mod:`wbc.sim.stress` -- robustness campaigns (``cursorial stress``).
"""

from wbc.sim.harness import PushDriver, SimConfig, SimLog, Simulation, route_mujoco_warnings, trunk_tilt

__all__ = ["PushDriver", "SimConfig", "SimLog", "Simulation", "route_mujoco_warnings", "trunk_tilt"]
