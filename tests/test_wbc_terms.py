"""The controller's per-tick kinematics agree with the tested reference implementations (the
readable Pinocchio terms of ``reference_terms.py`` and Pinocchio's own functions)."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROBOT_ROOTS, random_state
from reference_terms import TickTerms


@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_tick_terms_match_reference_computations(load_robot, name, root):
    robot = load_robot(name, root)
    terms = TickTerms(robot)
    rng = np.random.default_rng(7)
    data = robot.model.createData()
    for _ in range(20):
        q, v = random_state(robot, rng)
        terms.update(q, v)
        M = pin.crba(robot.model, data, q)
        assert np.allclose(terms.M, np.triu(M) + np.triu(M, 1).T, atol=1e-10)
        assert np.allclose(terms.h, pin.nonLinearEffects(robot.model, data, q, v), atol=1e-9)
        assert np.allclose(terms.B, robot.actuation_matrix(q, robot.update_kinematics(q, data)), atol=1e-10)
        assert np.allclose(terms.p_feet, robot.foot_positions(q, data), atol=1e-12)
        if terms.has_strokes:
            t = robot.actuation.transmission
            robot.update_kinematics(q, data)
            assert np.allclose(terms.strokes, t.strokes(data), atol=1e-12)


@pytest.mark.parametrize("root", ["planar", "free"])
def test_stroke_drift_is_the_second_derivative_at_zero_acceleration(load_robot, root):
    """s(q (+) v t) follows a = 0; its second time derivative at t = 0 is the drift term."""
    robot = load_robot("pantograph", root)
    terms = TickTerms(robot)
    t = robot.actuation.transmission
    data = robot.model.createData()
    rng = np.random.default_rng(8)
    h = 1e-4
    for _ in range(20):
        q, v = random_state(robot, rng)
        terms.update(q, v)

        def s_at(dt, q=q, v=v):
            qq = pin.integrate(robot.model, q, v * dt)
            pin.framesForwardKinematics(robot.model, data, qq)
            return t.strokes(data)

        fd = (s_at(h) - 2 * s_at(0.0) + s_at(-h)) / h**2
        assert np.allclose(terms.stroke_drift, fd, rtol=1e-5, atol=1e-5 * (1 + np.abs(fd).max()))
        # the slower per-leg implementation agrees
        pin.forwardKinematics(robot.model, data, q, v, np.zeros(robot.nv))
        pin.updateFramePlacements(robot.model, data)
        assert np.allclose(t.stroke_drift(robot.model, data, v), terms.stroke_drift, atol=1e-9)


#: every attribute the tasks, constraints, reference sources and the harness read
TERM_NAMES = (
    "M h B J_feet dJv_feet p_feet v_feet J_trunk dJv_trunk trunk_rotation trunk_position trunk_velocity "
    "com vcom p_hips strokes stroke_drift actuator_rates force_lo force_hi state_sum"
).split()


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "casadi-vm"])
@pytest.mark.parametrize("name,root", ROBOT_ROOTS)
def test_compiled_terms_agree_with_the_pinocchio_terms(load_robot, name, root, compiled):
    """Two implementations of the same quantities: Pinocchio calls plus numpy (the reference) and
    one generated CasADi function of the SX model (compiled C, or CasADi's virtual machine)."""
    from wbc.compiled_terms import CompiledTickTerms

    robot = load_robot(name, root)
    ref, fast = TickTerms(robot), CompiledTickTerms(robot, compiled=compiled)
    rng = np.random.default_rng(9)
    for _ in range(10):
        q, v = random_state(robot, rng)
        v = v * 3.0  # drift terms grow with v^2: test them where they matter
        ref.update(q, v)
        fast.update(q, v)
        for key in TERM_NAMES:
            a, b = getattr(ref, key), getattr(fast, key)
            assert a.shape == b.shape, key
            assert np.abs(a - b).max() <= 1e-10 * (1.0 + np.abs(a).max()), key


def test_unknown_backend_names_the_choices():
    from wbc import WbcError
    from wbc.qp import WbcConfig

    with pytest.raises(WbcError, match="backend 'fast'; valid choices: compiled, casadi-vm"):
        WbcConfig(backend="fast")


def test_without_a_working_c_compiler_the_terms_run_in_casadis_virtual_machine(load_robot, tmp_path, monkeypatch):
    """A failed compile (here ``CC=false``) is logged, caches nothing and falls back to the same
    function in CasADi's virtual machine, with the same numbers."""
    from wbc import compiled_terms

    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")
    monkeypatch.setattr(compiled_terms, "_FUNCTIONS", {})
    robot = load_robot("pantograph", "planar")
    fast = compiled_terms.CompiledTickTerms(robot)
    assert fast.function.class_name() == "SXFunction", "no library was built, so the function is the SX one"
    assert not list(tmp_path.rglob("*.so"))
    assert_terms_agree(TickTerms(robot), fast, *random_state(robot, np.random.default_rng(10)))


def test_generated_terms_follow_the_cylinders_rod_speed_limit(load_robot):
    """The force-velocity envelope is generated with the cylinders' limits, so they key the cache:
    another rod-speed limit gets another function (not a stale library), with its own envelope."""
    import numpy as np

    from robots.hydraulics import force_envelope
    from wbc.compiled_terms import CompiledTickTerms

    robot = load_robot("pantograph", "planar")
    tr = robot.actuation.transmission
    q = robot.q_standing.copy()
    v = np.zeros(robot.nv)
    v[0], v[3:] = 2.0, np.linspace(-6.0, 6.0, robot.nv - 3)
    before = CompiledTickTerms(robot, compiled=False)
    saved = tr.rod_speed_max_m_s.copy()
    try:
        tr.rod_speed_max_m_s[:] = 1.5 * saved
        after = CompiledTickTerms(robot, compiled=False).update(q, v)
        assert after.fingerprint != before.fingerprint
        rates = after.stroke_jacobian @ v
        assert np.abs(rates).max() > 1.0  # the envelope is active somewhere
        lo, hi = force_envelope(rates, tr.force_max_n, -tr.force_min_n, tr.rod_speed_max_m_s)
        assert np.allclose(after.force_hi, hi) and np.allclose(after.force_lo, lo)
    finally:
        tr.rod_speed_max_m_s[:] = saved


def test_compiled_libraries_are_keyed_by_the_host_instruction_set(load_robot, tmp_path, monkeypatch):
    """Libraries are compiled for the host CPU (-march=native): a machine with other instruction-set
    extensions, sharing the cache, gets its own library, and the one built here computes the same
    numbers as CasADi's virtual machine."""
    from wbc import compiled_terms

    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled_terms, "_FUNCTIONS", {})
    robot = load_robot("pantograph", "planar")
    isa = compiled_terms.host_isa()
    assert isa.split("|")[0], "the machine is named"
    here = compiled_terms.CompiledTickTerms(robot)
    assert len(list(tmp_path.rglob("*.so"))) == 1
    monkeypatch.setattr(compiled_terms, "host_isa", lambda: isa + " avx1024")
    other = compiled_terms.CompiledTickTerms(robot)
    assert other.fingerprint != here.fingerprint
    assert len(list(tmp_path.rglob("*.so"))) == 2, "the other CPU compiled its own library"
    vm = compiled_terms.CompiledTickTerms(robot, compiled=False)
    assert_terms_agree(vm, here, *random_state(robot, np.random.default_rng(11)))


def assert_terms_agree(ref, other, q, v) -> None:
    """Every term of ``other`` equals ``ref``'s at (q, v) to 1e-10 relative."""
    ref.update(q, v)
    other.update(q, v)
    for key in TERM_NAMES:
        a = getattr(ref, key)
        assert np.abs(a - getattr(other, key)).max() <= 1e-10 * (1.0 + np.abs(a).max()), key


def test_a_missing_library_asked_for_twice_at_once_is_compiled_once(tmp_path, monkeypatch):
    """Processes sharing a cache (a Dask cluster's workers, the suite's compile warm-up) compile a
    library once: the first to take its lock compiles, the other waits and loads the same library
    (here two threads; each opens the lock file itself, as two processes do)."""
    import threading
    import time

    import casadi as ca

    from wbc import compiled_terms

    monkeypatch.setenv("CURSORIAL_CACHE", str(tmp_path))
    monkeypatch.setattr(compiled_terms, "_FUNCTIONS", {})
    builds = []
    start = threading.Barrier(2)

    def build():
        builds.append(threading.get_ident())
        time.sleep(0.5)  # both threads are past the existence check before the library appears
        x = ca.SX.sym("x", 3)
        return ca.Function("twice", [x], [2.0 * x])

    results = {}

    def ask(i):
        start.wait()
        results[i] = compiled_terms.cached_function("twice-test", "terms", "twice", build)

    threads = [threading.Thread(target=ask, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(builds) == 1, "compiled twice"
    assert [p.name for p in (tmp_path / "terms").glob("*.so")] == ["twice-test.so"]
    for fn in results.values():
        assert fn.class_name() != "SXFunction"
        np.testing.assert_array_equal(np.array(fn([1.0, 2.0, 3.0])).ravel(), [2.0, 4.0, 6.0])
