import os

# before numpy, proxsuite and mujoco load (as the CLI does): headless rendering, one thread each
# (OpenMP reductions in ProxSuite make closed-loop runs differ bit for bit from run to run)
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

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
def gait_file(solved_gait, tmp_path_factory):
    """``gait_file(robot, root, gait, speed_m_s, reference="auto")``: the :func:`solved_gait`
    written once as a gait file (``ocp.gaitfile.save``) in a folder of the session; its path."""
    from ocp import gaitfile

    folder = tmp_path_factory.mktemp("gaits")
    paths = {}

    def _path(name, root, gait, speed_m_s, reference="auto"):
        key = (name, root, gait, float(speed_m_s), reference)
        if key not in paths:
            target = folder / f"{name}-{root}-{gait}-{float(speed_m_s):g}-{reference}.npz"
            paths[key] = gaitfile.save(solved_gait(*key).gait, target)
        return paths[key]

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
