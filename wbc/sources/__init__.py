"""Reference sources of the whole-body controller: what the QP should track, tick by tick.

Each is a :class:`wbc.controller.ReferenceSource` in a file of its own, with the settings it was
tuned with beside it:

* :mod:`wbc.sources.standing` -- hold a standing pose on four feet;
* :mod:`wbc.sources.template` -- template mode: the paper's spring-mass controllers on the measured
  full body (:func:`~wbc.sources.template.template_source`);
* :mod:`wbc.sources.gait` -- gait mode: an OCP gait file or a gait library, played by an
  event-driven phase machine (:func:`~wbc.sources.gait.gait_source`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class SourceSetup(NamedTuple):
    """A reference source ready to run: the source, the state the run starts from, and the QP
    configuration (:class:`wbc.qp.WbcConfig`) it was tuned with."""

    source: object
    q0: np.ndarray
    v0: np.ndarray
    config: object
