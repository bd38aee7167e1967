"""cursorial: spring-mass templates -> periodic full-body gaits -> 1 kHz whole-body control in MuJoCo.

This package holds only the command line (``cursorial ...``) and the end-to-end jobs that span the
three layers ``robots`` <- ``ocp`` <- ``wbc``.
"""

__version__ = "0.1.0"
