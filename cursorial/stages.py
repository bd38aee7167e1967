"""Stages of ``cursorial demo``; each returns a dict with a one-line summary under ``line``."""

from __future__ import annotations

from pathlib import Path

from robots.errors import CursorialError


class StageMissing(Exception):
    """The layer a stage needs is not built yet."""


def prepare_out(out: Path) -> Path:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise CursorialError(f"output folder {str(out)!r} is not writable ({exc.strerror})") from None
    return out


def robots_stage(out: Path, context: dict) -> dict:
    import robots

    rows = [robots.load(name, "planar").summary() for name in robots.available()]
    line = "; ".join(f"{r['name']} {r['mass_kg']} kg, {r['nv']} dof, {r['actuators']} actuators" for r in rows)
    return {"robots": rows, "line": line}


def template_stage(out: Path, context: dict) -> dict:
    raise StageMissing("periodic template orbits (issue: templates)")


def ocp_stage(out: Path, context: dict) -> dict:
    raise StageMissing("full-body periodic OCP (issue: OCP)")


def sim_stage(out: Path, context: dict) -> dict:
    raise StageMissing("1 kHz whole-body controller in MuJoCo (issue: WBC)")


def compare_stage(out: Path, context: dict) -> dict:
    raise StageMissing("template vs full body comparison (issue: demo)")
