"""Offline gait generation: templates (SLIP, D-SLIP, bound, gallop), symbolic full-body dynamics,
the periodic multiple-shooting OCP, gait files and gait libraries. Depends on ``robots`` only."""

from robots.errors import CursorialError


class OcpError(CursorialError):
    """Errors of the offline gait generation layer."""
