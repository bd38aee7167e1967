import os

# before numpy, proxsuite and mujoco load (as the CLI does): headless rendering, one thread each
# (OpenMP reductions in ProxSuite make closed-loop runs differ bit for bit from run to run)
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

# --------------------------------------------------- the warm-up (compile_warmup.py) and the session's gait files
_SESSION: dict = {}


def pytest_addoption(parser):
    parser.addoption(
        "--no-compile-warmup",
        action="store_true",
        help="make the suite's compiled libraries and gait files in the tests that need them, not ahead of them "
        "in a process of their own (tests/compile_warmup.py)",
    )


#: under pytest-xdist (``make test`` runs ``pytest -n auto``) the controller makes the session's gait folder and
#: hands it to its workers in this variable, so that they and the warm-up share it
_GAITS_ENV = "CURSORIAL_TEST_GAITS"


def _xdist_worker() -> str | None:
    """This process's pytest-xdist worker id (``gw0``, ``gw1``, ...), None outside a worker."""
    return os.environ.get("PYTEST_XDIST_WORKER")


def _is_controller(config) -> bool:
    """The process that hands the tests to pytest-xdist's workers (and runs none itself)."""
    return _xdist_worker() is None and getattr(config.option, "dist", "no") != "no"


def pytest_configure(config):
    if _is_controller(config):  # before the workers start: they inherit the environment
        os.environ[_GAITS_ENV] = str(session_gait_folder())


def session_gait_folder() -> Path:
    """The session's folder of gait files (:func:`gait_file`), shared with the warm-up and with the other
    xdist workers; removed at the end by the process that made it."""
    if "gaits" not in _SESSION:
        shared = os.environ.get(_GAITS_ENV)
        if shared and _xdist_worker() is not None:
            return Path(shared)
        _SESSION["gaits"] = Path(tempfile.mkdtemp(prefix="cursorial-test-gaits-"))
    return _SESSION["gaits"]


def pytest_collection_finish(session):
    """Start tests/compile_warmup.py for the collected test files (see its docstring); under xdist, the first
    worker starts it (every worker collects the whole session), the others find its work in the shared cache."""
    import compile_warmup

    import wbc
    from wbc.compiled_terms import _compiler

    if session.config.getoption("--no-compile-warmup") or session.config.getoption("collectonly"):
        return
    if _xdist_worker() not in (None, "gw0"):
        return
    entries = compile_warmup.entries_for({item.path.name for item in session.items})
    # without a C compiler everything runs in CasADi's virtual machine; without fcntl nothing locks
    if not entries or _compiler() is None or os.name != "posix":
        return
    # the child imports the same packages as this process, whether installed or not
    root = str(Path(wbc.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])])}
    output = tempfile.TemporaryFile(mode="w+")
    args = [sys.executable, compile_warmup.__file__, str(session_gait_folder()), json.dumps(entries)]
    _SESSION["output"] = output
    _SESSION["warmup"] = subprocess.Popen(args, stdout=output, stderr=subprocess.STDOUT, env=env)


_WARMUP_REPORT = "warmup-report.json"  # the first xdist worker's account of the warm-up, for the controller


def _warmup_report():
    """``(exit code, output lines)`` of this process's warm-up, or None if it started none."""
    proc = _SESSION.get("warmup")
    if proc is None:
        return None
    out = _SESSION["output"]
    out.seek(0)
    return proc.returncode, out.read().splitlines()


def pytest_sessionfinish(session, exitstatus):
    proc = _SESSION.get("warmup")
    if proc is not None and proc.poll() is None:  # the tests ended first (-x, -k): its work is not needed
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    report = _warmup_report()
    if report is not None and _xdist_worker() is not None:  # a worker's summary is not shown: hand it over
        (session_gait_folder() / _WARMUP_REPORT).write_text(json.dumps(report))
    if "gaits" in _SESSION:
        path = _SESSION["gaits"] / _WARMUP_REPORT
        if path.exists():
            _SESSION["worker_warmup"] = tuple(json.loads(path.read_text()))
        shutil.rmtree(_SESSION["gaits"], ignore_errors=True)


def pytest_terminal_summary(terminalreporter):
    report = _warmup_report() or _SESSION.get("worker_warmup")
    if report is None:
        return
    returncode, lines = report
    if returncode not in (0, -15, 143):  # a failed warm-up costs time, not results: say so
        terminalreporter.write_line(f"warm-up (tests/compile_warmup.py) exited {returncode}:")
        for line in lines[-20:]:
            terminalreporter.write_line(f"  {line}")
    elif terminalreporter.verbosity > 0:
        terminalreporter.write_line("warm-up (tests/compile_warmup.py): " + "; ".join(lines))


ROBOT_ROOTS = [(r, root) for r in ("pantograph", "solo12") for root in ("planar", "free")]


def standing_config():
    """The whole-body QP of the tests' standing robot: the default weights with the trunk's forward
    position held too (kp_x 100 1/s^2), so a pushed robot returns to where it stood.

    No command runs this configuration, so its generated functions run in CasADi's virtual machine:
    the same functions as the compiled code (``test_wbc_qp`` checks the two against each other), a
    few seconds slower over a short run than compiled code, but no compiling (5-25 s per robot and
    root, twice: the QP and its soft-contact fallback)."""
    from wbc.qp import WbcConfig
    from wbc.tasks import TrunkGains

    return WbcConfig(trunk=TrunkGains(kp=(100.0, 100.0, 100.0, 200.0, 200.0, 100.0)), backend="casadi-vm")


@pytest.fixture(scope="session")
def load_robot():
    import robots

    cache = {}

    def _load(name, root):
        if (name, root) not in cache:
            cache[(name, root)] = robots.load(name, root)
        return cache[(name, root)]

    return _load


@pytest.fixture(scope="session")
def solved_gait(load_robot):
    """``solved_gait(robot, root, gait, speed_m_s, reference="auto")``: the
    :class:`~ocp.gait.GaitResult` of ``ocp.gait.generate`` for those arguments, solved once per
    session (1-8 s of IPOPT each) and shared by every test that asks for it. Its arrays are
    read-only, so no test can change the gait another one reads."""
    from ocp.gait import generate

    cache = {}

    def _solve(name, root, gait, speed_m_s, reference="auto"):
        key = (name, root, gait, float(speed_m_s), reference)
        if key not in cache:
            result = generate(load_robot(name, root), gait, speed_m_s, reference=reference)
            for arr in (result.gait.t, result.gait.q, result.gait.v, result.gait.a, result.gait.u, result.gait.f):
                arr.setflags(write=False)
            result.gait.contact.setflags(write=False)
            cache[key] = result
        return cache[key]

    return _solve


@pytest.fixture(scope="session")
def gait_file():
    """``gait_file(robot, root, gait, speed_m_s, reference="auto")``: the path of that stride's gait
    file (``ocp.gait.generate``, 1-8 s of IPOPT), solved once per session by this process or by the
    warm-up (whichever asks first: :func:`compile_warmup.made_once`) and shared by every test that
    asks for it."""
    from compile_warmup import gait_path, made_once, solve_gait_file

    def _path(*args):
        return made_once(gait_path(session_gait_folder(), *args), lambda path: solve_gait_file(path, *args))

    return _path


def random_state(robot, rng, height=1.5):
    """A random configuration within joint limits (root anywhere, random orientation) and velocity."""
    model = robot.model
    q = np.zeros(model.nq)
    nr = robot.state_map.n_root_q
    for i in range(nr, model.nq):
        q[i] = rng.uniform(max(model.lowerPositionLimit[i], -np.pi), min(model.upperPositionLimit[i], np.pi))
    if robot.root == "planar":
        q[:3] = [rng.uniform(-1, 1), height + rng.uniform(-0.2, 0.2), rng.uniform(-0.6, 0.6)]
    else:
        quat = rng.normal(size=4)
        q[:3] = [rng.uniform(-1, 1), rng.uniform(-1, 1), height]
        q[3:7] = quat / np.linalg.norm(quat)
    v = rng.normal(size=model.nv)
    return q, v
