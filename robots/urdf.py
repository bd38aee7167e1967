"""A URDF as both engines read it: parsed once, degenerate inertias repaired the same way for both.

URDFs as shipped often carry inertias no rigid body can have: a dummy root link with a 1e-6 kg
mass whose inertia matrix has a zero or negative eigenvalue, or principal moments that break the
triangle inequality A + B >= C (a camera modelled as a flat plate). Pinocchio takes them as they
are; MuJoCo refuses them (``inertia must have positive eigenvalues``, ``inertia must satisfy A + B
>= C``) and its own fix (``balanceinertia``) changes only MuJoCo's copy, so the two engines would
no longer describe the same robot. Here the URDF's ``<inertia>`` is repaired before either engine
sees it: the principal moments (eigenvalues) of a link with mass are raised, the small ones only,
until they are positive and satisfy the triangle inequality; the principal axes are kept. Both
engines then read the same repaired text (:func:`read_urdf`), and one warning line names the links.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots.errors import RobotError

log = logging.getLogger("cursorial.robots")

#: the smallest principal moment kept, relative to the largest (MuJoCo needs them positive)
MIN_MOMENT_RATIO = 1e-6
#: margin on the triangle inequality, relative to the largest moment (MuJoCo re-derives the
#: principal moments from the matrix, to rounding)
TRIANGLE_MARGIN = 1e-9

_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


@dataclass(frozen=True)
class UrdfText:
    """A URDF parsed and repaired: ``root`` the ``<robot>`` element (meshes kept), ``text`` the XML
    both engines read, ``repaired`` the links whose inertias were raised."""

    path: Path
    root: ET.Element
    text: str
    repaired: tuple[str, ...]


_WARNED: set[Path] = set()


def read_urdf(path: Path) -> UrdfText:
    """Parse the URDF at ``path`` and repair its degenerate inertias (one warning line per file and
    process naming the links)."""
    path = Path(path)
    if not path.is_file():
        raise RobotError(f"robot description file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{path}: malformed URDF ({exc})") from None
    repaired = repair_inertias(root, path)
    if repaired and path not in _WARNED:
        _WARNED.add(path)
        log.warning(
            "%s: degenerate inertias of %d link(s) raised to positive moments meeting A + B >= C "
            "(the same for Pinocchio and MuJoCo): %s",
            path.name,
            len(repaired),
            ", ".join(repaired),
        )
    return UrdfText(path=path, root=root, text=ET.tostring(root, encoding="unicode"), repaired=tuple(repaired))


def inertia_matrix(el: ET.Element) -> np.ndarray:
    """The 3 x 3 matrix of a URDF ``<inertia>`` element (kg m^2)."""
    v = {k: float(el.get(k, "0")) for k in _INERTIA_KEYS}
    return np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )


def repaired_moments(moments: np.ndarray) -> np.ndarray:
    """Principal moments raised to be positive and to satisfy the triangle inequality: the
    largest is kept, the others raised (the smallest first) as little as that needs."""
    e = np.sort(np.asarray(moments, dtype=float))
    top = e[2]
    floor = MIN_MOMENT_RATIO * top
    e[1] = max(e[1], floor)
    e[0] = max(e[0], floor, top - e[1] + TRIANGLE_MARGIN * top)
    return e


def is_degenerate(inertia: np.ndarray) -> bool:
    """What MuJoCo rejects: a non-zero inertia with a non-positive principal moment, or principal
    moments A <= B <= C with A + B < C."""
    if not np.any(inertia):
        return False  # a point mass (or a massless link): both engines take it
    e = np.linalg.eigvalsh(inertia)
    return bool(e[0] <= MIN_MOMENT_RATIO * 1e-3 * e[2] or e[0] + e[1] < e[2] * (1.0 - 1e-12))


def repair_inertias(root: ET.Element, path: Path) -> list[str]:
    """Repair every link's ``<inertia>`` in place (links with mass only); returns their names."""
    repaired = []
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el, inertia_el = inertial.find("mass"), inertial.find("inertia")
        if mass_el is None or inertia_el is None:
            continue
        try:
            mass = float(mass_el.get("value", "0"))
            inertia = inertia_matrix(inertia_el)
        except ValueError:
            raise RobotError(f"{path}: link {link.get('name')!r} has a non-numeric mass or inertia") from None
        if mass <= 0.0 or not is_degenerate(inertia):
            continue
        e, axes = np.linalg.eigh(inertia)  # ascending, as repaired_moments returns them
        fixed = axes @ np.diag(repaired_moments(e)) @ axes.T
        fixed = 0.5 * (fixed + fixed.T)
        for (i, j), key in zip(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), _INERTIA_KEYS, strict=True):
            inertia_el.set(key, repr(float(fixed[i, j])))
        repaired.append(link.get("name"))
    return repaired
