"""``cursorial template NAME``: the paper's Section-4 runs and periodic orbits (NAME: slip, dslip, or a
gait with a template, :func:`ocp.templates.models.template_names`).

Scenario: ``--preset paper|tuned --profile paper|const:V --duration S --out DIR`` writes
``DIR/log.npz`` (1 kHz arrays), ``DIR/summary.json`` and ``DIR/<template>.png`` (speed, height,
pitch with set-points; leg forces). Periodic orbit: ``--periodic --speed V --out DIR`` writes
``DIR/orbit.json`` and ``DIR/orbit.npz`` (see :mod:`ocp.templates.periodic`); ``V`` from 0 to 20
m/s (:data:`ocp.gait.SPEED_RANGE_M_S`, the ``const:V`` profile's range). When Newton does not
converge (residual above :data:`ORBIT_RESIDUAL_MAX`) it is one error line with the residual and
the iteration count, exit code 2, and nothing written.

Every argument (template, preset, robot, profile, duration, speed) and the output folder's
writability are checked before any work, and ``DIR`` is created only once there is something to
write in it: a bad argument or a failed run leaves no folder behind. Files are written to a
temporary name and renamed, so an error leaves no half-written file.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from contextlib import contextmanager
from pathlib import Path

from cursorial.commands.robots import ROBOT_HELP, robot_argument
from robots.errors import CursorialError
from robots.files import atomic_path, atomic_write_json, atomic_write_npz, check_output_folder

#: largest fixed-point residual of an orbit ``--periodic`` writes (max |P(y) - y|, |speed error|; SI
#: units): Newton stops at 1e-10 when it converges (ocp.templates.periodic.find_orbit)
ORBIT_RESIDUAL_MAX = 1e-6


def register(sub: argparse._SubParsersAction) -> None:
    from ocp.templates.models import PRESETS, template_names

    p = sub.add_parser("template", help="spring-mass templates: Section-4 runs, periodic strides")
    p.add_argument("name", choices=template_names(), help="template model")
    p.add_argument("--preset", choices=PRESETS, default="tuned", help="gain preset (default tuned)")
    p.add_argument("--profile", default="paper", help="speed profile: paper | const:V (default paper)")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds (default: profile's)")
    p.add_argument("--periodic", action="store_true", help="find the periodic stride instead of a run")
    p.add_argument("--speed", type=float, default=3.0, help="target speed of --periodic (m/s, 0 to 20)")
    p.add_argument(
        "--robot",
        default=None,
        type=robot_argument,
        help="take mass, pitch inertia, hips and leg length from this robot (planar); " + ROBOT_HELP,
    )
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=_run)


@contextmanager
def _writing(out: Path):
    """Create ``out`` (and missing parents) for writing; if writing fails, remove what was created."""
    created = None
    for folder in (out, *out.parents):
        if folder.exists():
            break
        created = folder
    try:
        out.mkdir(parents=True, exist_ok=True)
        yield out
    except BaseException as exc:
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        if isinstance(exc, OSError):
            raise CursorialError(f"cannot write to output folder {str(out)!r}: {exc.strerror or exc}") from None
        raise


def _progress(total: float):
    if not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(total=round(total), unit="sim-s", leave=False)

    def update(t: float) -> None:
        bar.n = round(t)
        bar.refresh()

    return update, bar


def _run(args: argparse.Namespace) -> int:
    from ocp.gait import check_speed
    from ocp.templates import models, periodic, scenario

    # every argument first, then the folder's writability; the folder itself only once there is output
    if args.robot:
        import robots
        from ocp.templates.robot import template_for_robot

        model = template_for_robot(args.name, robots.load(args.robot, "planar"), args.preset)
    else:
        model = models.build(args.name, args.preset)
    if args.periodic:
        speed = check_speed(args.speed, "periodic speed")
    else:
        prof = scenario.parse_profile(args.profile)
        duration = prof.default_duration_s if args.duration is None else args.duration
        if not (math.isfinite(duration) and duration > 0):
            raise CursorialError(f"duration {args.duration!r} s must be a positive number of seconds")
    out = check_output_folder(args.out)
    if args.periodic:
        orbit = periodic.find_orbit(model, speed)
        if not orbit.fixed_point_residual <= ORBIT_RESIDUAL_MAX:
            raise CursorialError(
                f"no periodic stride of {model.name} at {speed:g} m/s: Newton stopped at residual "
                f"{orbit.fixed_point_residual:.3g} after {orbit.newton_iterations} iterations (at most "
                f"{ORBIT_RESIDUAL_MAX:g} needed); no orbit written"
            )
        info, arrays = periodic.export(orbit)
        with _writing(out):
            atomic_write_npz(out / "orbit.npz", arrays)
            atomic_write_json(out / "orbit.json", info)
        print(
            json.dumps(
                {
                    k: info[k]
                    for k in ("period_s", "stride_length_m", "speed_m_s", "fixed_point_residual", "floquet_abs")
                }
            )
        )
        return 0
    update, bar = _progress(duration)
    try:
        res, summary = scenario.run(model, profile=prof, duration_s=duration, progress=update)
    finally:
        if bar is not None:
            bar.close()
    log = res.log or {}
    arrays = dict(log)
    arrays["leg_names"] = [leg.name for leg in model.legs]
    with _writing(out):
        atomic_write_npz(out / "log.npz", arrays)
        if log:
            with atomic_path(out / f"{model.name}.png") as tmp:
                scenario.plot(model, log, tmp, f"{model.name} ({model.preset}, {prof.name})")
        atomic_write_json(out / "summary.json", summary)
    keys = ("fell", "speed_rms_error_m_s", "apex_height_range_m", "pitch_range_rad", "strides", "wall_s")
    print(json.dumps({k: summary.get(k) for k in keys}))
    return 0
