"""Online control: the 1 kHz ProxSuite whole-body QP, event-driven gait phases and the MuJoCo
simulation harness. Depends on ``robots`` and ``ocp``."""

from robots.errors import CursorialError


class WbcError(CursorialError):
    """Errors of the online control layer."""
