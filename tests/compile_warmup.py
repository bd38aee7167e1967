"""The suite's compiled libraries and gait files, made ahead of the tests that use them, on another core.

From an empty compile cache (``$CURSORIAL_CACHE``) the default suite compiles 16 generated functions
(5-25 s of ``cc -O2`` each) and solves a few gaits, one after the other, while the machine's second
core idles. When a session starts, ``conftest.py`` runs this file in a process of its own with the
:data:`PLAN` entries whose test files were collected. It builds what those tests build (the same
``SimRequest`` runs, the same QPs), so the libraries go through wbc's own cache
(:func:`wbc.compiled_terms.cached_function`) and the gait files through :func:`made_once`: the first
process to lock a library or a file makes it, the other waits and loads it. Nothing is made twice,
and a test never waits longer than it would have taken to make the thing itself. The plan runs in
the order the suite first needs things: in the whole suite most tests need none of them, so the
warm-up stays ahead (the first, the template run, is needed about 20 s into the session, by
``test_cli_errors``). Whatever the plan misses, the test that needs it makes, as without this file;
if this process fails, the tests still pass, only slower (the session's summary says so).

Under pytest-xdist (``make test``: ``pytest -n auto --dist loadfile``) the first worker starts it, and every worker
and the warm-up share one gait folder (made by the controller), so the locks above keep their one-maker rule across
the workers too.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

SIM_DURATION_S = 1.0  # the warm-up builds the runs, it does not run them

#: (entry, the test files that build it), in the order the suite first needs them. Entries:
#: ``["template_engine"]`` the compiled template engine (one C file, ~1 s of ``cc``); ``["template", robot,
#: root(, controller)]`` the template-mode run of ``cursorial sim bound``; ``["gait", robot,
#: root, gait, speed(, controller)]`` the session's gait file (``conftest.gait_file``) and gait mode's run of it
#: (under the MPC: its linearisation and the gait's generated horizon);
#: ``["qp", robot, root]`` the default WholeBodyQP; ``["terms", robot, root]`` the tick terms alone; ``["fit", robot,
#: root, template]`` the template fitted to the robot's limits (``ocp.templates.effort``, cached on disk: a few template
#: runs, which every process that builds that template mode or its OCP reference would otherwise wait for).
PLAN = (
    (
        ["template_engine"],
        (
            "test_templates_fast.py",
            "test_templates_io.py",
            "test_templates_periodic.py",
            "test_templates_scaling.py",
            "test_templates_stepper.py",
        ),
    ),
    (
        ["template", "pantograph", "planar"],
        (
            "test_cli_errors.py",
            "test_compare.py",
            "test_disturbances.py",
            "test_examples.py",
            "test_stress.py",
            "test_ticklog.py",
            "test_wbc_closed_loop.py",
        ),
    ),
    (
        ["fit", "pantograph", "planar", "gallop"],
        ("test_cli_errors.py", "test_ocp_reference.py", "test_templates_effort.py", "test_wbc_template_realisation.py"),
    ),
    (["gait", "pantograph", "planar", "bound", 3.0], ("test_compare.py", "test_ticklog.py", "test_wbc_gait_mode.py")),
    (
        ["gait", "pantograph", "planar", "bound", 3.0, "mpc"],
        ("test_compare.py", "test_mpc.py", "test_wbc_gait_mode.py"),
    ),
    (["template", "pantograph", "free", "mpc"], ("test_wbc_template_horizon.py",)),
    (["template", "solo12", "free", "mpc"], ("test_wbc_template_reach.py",)),
    (["gait", "solo12", "planar", "bound", 1.0], ("test_wbc_gait_mode_robots.py",)),
    (["gait", "pantograph", "free", "bound", 3.0], ("test_wbc_gait_mode_robots.py",)),
    *((["qp", name, root], ("test_wbc_qp.py",)) for name in ("pantograph", "solo12") for root in ("planar", "free")),
    *(
        (["terms", name, root], ("test_wbc_terms.py",))
        for name in ("pantograph", "solo12")
        for root in ("planar", "free")
    ),
)


def entries_for(test_files) -> list[list]:
    """The plan's entries that the collected ``test_files`` (base names) build."""
    files = set(test_files)
    return [entry for entry, users in PLAN if files & set(users)]


def gait_path(folder: Path, name: str, root: str, gait: str, speed_m_s: float, reference: str = "auto") -> Path:
    """Where the session keeps the gait file of those arguments."""
    return Path(folder) / f"{name}-{root}-{gait}-{float(speed_m_s):g}-{reference}.npz"


def made_once(path: Path, make) -> Path:
    """``path``, made by ``make(path)`` (which writes it atomically) unless it exists. The first
    process to lock it makes it; another one asking meanwhile waits, then finds it made."""
    try:
        import fcntl
    except ImportError:  # not POSIX: conftest starts no warm-up, so no other process asks
        if not path.exists():
            make(path)
        return path
    with open(path.with_suffix(".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not path.exists():
            make(path)
    return path


def solve_gait_file(path: Path, name: str, root: str, gait: str, speed_m_s: float, reference: str = "auto") -> None:
    """One stride solved (``ocp.gait.generate``) and written to ``path``."""
    import robots
    from ocp import gaitfile
    from ocp.gait import generate

    gaitfile.save(generate(robots.load(name, root), gait, speed_m_s, reference=reference).gait, path)


def build(entry: list, gaits: Path) -> None:
    """Build what the tests build for one entry (their libraries compile on the way, if missing)."""
    import robots
    from wbc.compiled_terms import CompiledTickTerms
    from wbc.qp import WholeBodyQP
    from wbc.sim.run import SimRequest
    from wbc.sim.run import build as build_run

    if entry == ["template_engine"]:  # the compiled template engine (ocp.templates.engine.fast)
        from ocp.templates.engine import fast

        fast.library()
        return
    what, name, root, *rest = entry
    if what == "terms":
        CompiledTickTerms(robots.load(name, root))
    elif what == "qp":
        WholeBodyQP(robots.load(name, root))
    elif what == "template":
        controller = rest[0] if rest else "qp"
        build_run(
            SimRequest(
                gait="bound", robot=name, root=root, profile="paper", controller=controller, duration_s=SIM_DURATION_S
            )
        )
    elif what == "fit":
        from ocp.templates.robot import template_for_robot

        template_for_robot(rest[0], robots.load(name, root))
    elif what == "gait":
        gait, speed, *more = rest
        path = gait_path(gaits, name, root, gait, speed)
        made_once(path, lambda p: solve_gait_file(p, name, root, gait, speed))
        request = SimRequest(
            gait=gait,
            robot=name,
            root=root,
            profile=f"flying:{speed:g}",
            reference=str(path),
            controller=more[0] if more else "qp",
            duration_s=SIM_DURATION_S,
        )
        build_run(request)
    else:
        raise ValueError(f"unknown plan entry {entry!r}")


def main(argv: list[str]) -> int:
    # terminated by the session (it ended first): unwind, so a compile in progress leaves no files
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    gaits, entries = Path(argv[0]), json.loads(argv[1])
    for entry in entries:
        t0 = time.perf_counter()
        build(entry, gaits)
        print(f"{' '.join(map(str, entry))}: {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
