"""Robustness campaigns: how large a disturbance of each family a gait survives (``cursorial stress``).

For a gait, robot, root, reference and speed, the campaign first runs the undisturbed gait once per
seed (the *baseline*) and reads off when it is steady (its 1 s mean speed stays within 10 % of the
set-point), its stride period and where the trunk is when. Then, for every disturbance family
(:data:`FAMILIES`), direction, stride phase (pushes) and seed, a *chain* walks up the family's
ladder of magnitudes from that steady state until a run does not survive, and bisects between the
last magnitude survived and the first failed.

* **Survived**: no fall within the watch (:data:`POST_ONSET_S`, 10 s, unless the request says
  otherwise: ``StressRequest.watch_s``) after the disturbance's onset, and the
  mean forward speed over the run's last 3 s within 10 % of the set-point (``sim``'s "lost speed"
  test). When the undisturbed run itself does not hold the set-point, the campaign judges against
  the undisturbed run's own final speed instead and says so (``criterion``).
* **Onset**: one second after the baseline is steady (at least 2 s in), plus, per seed, a
  different fraction of a stride (:func:`onset_s`), so that seeds meet the gait in different
  states; pushes keep their stride phase and go one stride later per seed. Terrain starts where the
  baseline's trunk is at that time (+0.3 m). Seeds also seed the rough terrain and any sensor noise.
* **largest_survived** per family and direction: the smallest over seeds and phases of each chain's
  largest survived magnitude ("largest" meaning "most severe": for friction and supply the lowest
  value).

Cases run through a ``concurrent.futures`` executor: a local process pool by default, a Dask cluster
with a scheduler address (:func:`ocp.library.make_executor`). Cases carry the reference gait file as
bytes, so workers need no shared disk. ``stress.json`` (schema :data:`SCHEMA`) holds every case;
``table.md`` and ``survival.png`` summarise it.
"""

from __future__ import annotations

import hashlib
import math
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robots.actuation import ActuationKind
from robots.errors import choices_message
from robots.files import atomic_path, atomic_write_json, atomic_write_text
from wbc import WbcError
from wbc.sim import disturbances as D

SCHEMA = "cursorial.stress/1"
#: every case runs this long after its disturbance's onset (s): the default watch
POST_ONSET_S = 10.0
#: the shortest watch a request may ask for (s): the speed test's final window and one stride
MIN_WATCH_S = 4.0
#: the speed must come back within this fraction of the criterion speed
SPEED_TOLERANCE = 0.10
#: the baseline may take this long to become steady (s, after the start of the speed hold)
SETTLE_MAX_S = 15.0
SUITES = ("quick", "full")
STARTS = ("flying", "ramp")
GOLDEN = 0.6180339887498949


# ----------------------------------------------------------------------------------------------
# families: ladders of magnitudes and how a magnitude and direction become a disturbance
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Family:
    """One disturbance family in a campaign.

    ``ladder``: magnitudes in increasing severity, in ``unit`` (times the robot's mass for pushes,
    given as a speed change; times l0 / 0.6 m for lengths); ``nominal``: the undisturbed value
    (where bisection starts when the first rung already fails); ``directions``: how a magnitude is
    applied (sign or axis); ``free_only``: directions that need a free root. The quick suite takes
    every other rung and ``quick_directions``."""

    name: str
    unit: str
    ladder: tuple[float, ...]
    nominal: float = 0.0
    directions: tuple[str, ...] = ("",)
    quick_directions: tuple[str, ...] | None = None
    free_only: tuple[str, ...] = ()
    integer: bool = False
    scale: str = ""  # "mass_speed": x robot mass (N s from m/s), "leg": x l0 / 0.6 m
    cylinders_only: bool = False
    #: "higher": larger values are more severe; "lower": smaller (friction, supply)
    more_severe: str = "higher"

    def applies(self, robot) -> bool:
        return not self.cylinders_only or robot.actuation.kind == ActuationKind.HYDRAULIC_CYLINDER

    def directions_for(self, robot, suite: str) -> tuple[str, ...]:
        dirs = self.quick_directions if (suite == "quick" and self.quick_directions) else self.directions
        return tuple(d for d in dirs if robot.root_kind.lateral_axes or d not in self.free_only)

    def factor(self, robot) -> float:
        if self.scale == "mass_speed":
            return float(robot.mass_kg)
        if self.scale == "leg":
            return float(robot.leg_rest_length_m) / 0.6
        return 1.0

    def magnitudes(self, robot, suite: str) -> tuple[float, ...]:
        rungs = self.ladder[::2] if suite == "quick" else self.ladder
        f = self.factor(robot)
        return tuple(round(m * f, 6) if not self.integer else m for m in rungs)

    def nominal_for(self, robot) -> float:
        return float(robot.friction) if self.name == "friction" else self.nominal


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "push",
            "N s",
            (0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0, 3.0),
            directions=("+x", "-x", "+z", "-z", "+y", "-y"),
            quick_directions=("+x", "-x", "+y"),
            free_only=("+y", "-y"),
            scale="mass_speed",
        ),
        Family(
            "mass",
            "fraction of the trunk's mass",
            (0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5),
            directions=("+", "-"),
            quick_directions=("+",),
        ),
        Family(
            "com",
            "m",
            (0.01, 0.02, 0.04, 0.07, 0.1, 0.15, 0.2),
            directions=("+x", "-x", "+y"),
            quick_directions=("+x",),
            free_only=("+y",),
            scale="leg",
        ),
        Family("step", "m", (0.005, 0.01, 0.02, 0.04, 0.07, 0.1, 0.15), directions=("up", "down"), scale="leg"),
        Family("slope", "deg", (1.0, 2.0, 4.0, 7.0, 10.0, 15.0, 20.0), directions=("up", "down")),
        Family("rough", "m (amplitude)", (0.0025, 0.005, 0.01, 0.02, 0.04, 0.07), scale="leg"),
        Family("friction", "friction coefficient", (0.6, 0.4, 0.3, 0.2, 0.15, 0.1, 0.07, 0.05), more_severe="lower"),
        Family("latency", "ms", (1, 2, 3, 5, 8, 12, 20), integer=True),
        Family("imu", "rad (gyro: 10x in rad/s)", (0.002, 0.005, 0.01, 0.02, 0.05, 0.1)),
        Family("encoder", "rad", (0.0005, 0.001, 0.002, 0.005, 0.01, 0.02)),
        Family("contact-delay", "ms", (1, 2, 3, 5, 8, 12, 20), integer=True),
        Family("lag", "x force lag", (1.25, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0), nominal=1.0, cylinders_only=True),
        Family(
            "force-gain",
            "fraction of the force",
            (0.05, 0.1, 0.2, 0.3, 0.5, 0.7),
            directions=("-", "+"),
            quick_directions=("-",),
        ),
        Family(
            "supply",
            "x supply pressure",
            (0.9, 0.75, 0.6, 0.45, 0.3, 0.2, 0.1),
            nominal=1.0,
            cylinders_only=True,
            more_severe="lower",
        ),
    )
}

_AXES = {"x": 0, "y": 1, "z": 2}


def make_disturbance(
    family: str,
    magnitude: float,
    direction: str,
    onset_s: float,
    x_onset_m: float,
    seed: int,
    phase: float | None = None,
) -> D.Disturbance:
    """The disturbance of one case (``magnitude`` >= 0 on the family's ladder, ``direction`` a sign
    or axis)."""
    sign = -1.0 if direction.startswith("-") or direction == "down" else 1.0
    m = float(magnitude)
    t = round(onset_s, 6)
    if family == "push":
        imp = [0.0, 0.0, 0.0]
        imp[_AXES[direction[1]]] = sign * m
        return D.Push(t_s=t, impulse_n_s=tuple(imp), phase=phase)
    if family == "mass":
        return D.Mass(onset_s=t, fraction=sign * m)
    if family == "com":
        off = [0.0, 0.0]
        off[_AXES[direction[1]]] = sign * m
        return D.Com(onset_s=t, offset_m=tuple(off))
    x = round(x_onset_m, 4)
    if family == "step":
        return D.Step(x_m=x, height_m=sign * m)
    if family == "slope":
        return D.Slope(degrees=sign * m, x_m=x)
    if family == "rough":
        return D.Rough(amplitude_m=m, seed=int(seed), x_m=x)
    if family == "friction":
        return D.Friction(onset_s=t, mu=m)
    if family == "latency":
        return D.Latency(onset_s=t, ms=float(int(m)))
    if family == "imu":
        return D.Imu(onset_s=t, angle_rad=m, gyro_rad_s=10.0 * m)
    if family == "encoder":
        return D.Encoder(onset_s=t, rad=m)
    if family == "contact-delay":
        return D.ContactDelay(onset_s=t, ms=float(int(m)))
    if family == "lag":
        return D.Lag(onset_s=t, scale=m)
    if family == "force-gain":
        return D.ForceGain(onset_s=t, fraction=sign * m)
    if family == "supply":
        return D.Supply(onset_s=t, factor=m)
    raise WbcError(choices_message("stress family", family, FAMILIES))


# ----------------------------------------------------------------------------------------------
# the search along a ladder
# ----------------------------------------------------------------------------------------------


@dataclass
class Chain:
    """The magnitudes tried for one (family, direction, phase, seed): up the ladder until a failure,
    then ``bisect_steps`` bisections between the last survived and the first failed."""

    family: Family
    direction: str
    phase: float | None
    seed: int
    ladder: tuple[float, ...]
    nominal: float
    bisect_steps: int
    tried: list[tuple[float, bool]] = field(default_factory=list)
    _rung: int = 0
    _lo: float | None = None  # largest magnitude survived
    _hi: float | None = None  # smallest magnitude failed
    _bisected: int = 0

    def next_magnitude(self) -> float | None:
        if self._hi is None:
            return self.ladder[self._rung] if self._rung < len(self.ladder) else None
        if self._bisected >= self.bisect_steps:
            return None
        lo = self._lo if self._lo is not None else self.nominal
        hi = self._hi
        if self.family.integer:
            mid = (int(lo) + int(hi)) // 2
            return mid if int(lo) < mid < int(hi) else None
        if lo > 0.0 and hi > 0.0:
            return round(math.sqrt(lo * hi), 6)
        return round(0.5 * (lo + hi), 6)

    def record(self, magnitude: float, survived: bool) -> None:
        self.tried.append((magnitude, survived))
        if self._hi is None:
            self._rung += 1
            if survived:
                self._lo = magnitude
            else:
                self._hi = magnitude
            return
        self._bisected += 1
        if survived:
            self._lo = magnitude
        else:
            self._hi = magnitude

    @property
    def largest_survived(self) -> float | None:
        return self._lo

    @property
    def first_failed(self) -> float | None:
        return self._hi


# ----------------------------------------------------------------------------------------------
# one case (runs in a worker)
# ----------------------------------------------------------------------------------------------


_MATERIALISED: dict[str, str] = {}


def _reference_path(payload) -> str:
    """A worker's local copy of the reference (``template``, or gait files sent as bytes)."""
    if payload is None:
        return "template"
    digest = hashlib.sha1(b"".join(name.encode() + blob for name, blob in sorted(payload["files"].items()))).hexdigest()
    if digest not in _MATERIALISED:
        folder = Path(tempfile.mkdtemp(prefix=f"cursorial-stress-{digest[:8]}-"))
        for name, blob in payload["files"].items():
            (folder / name).write_bytes(blob)
        _MATERIALISED[digest] = str(folder if payload["kind"] == "library" else folder / payload["main"])
    return _MATERIALISED[digest]


def reference_payload(reference: str):
    """``template``, or the gait file / gait library folder as bytes for the workers."""
    if reference == "template":
        return None
    path = Path(reference)
    if path.is_dir():
        files = {
            p.name: p.read_bytes() for p in sorted(path.iterdir()) if p.is_file() and p.suffix in (".npz", ".json")
        }
        return {"kind": "library", "files": files}
    if not path.is_file():
        raise WbcError(f"reference {reference!r}: no such gait file or library folder; or give 'template'")
    return {"kind": "file", "main": path.name, "files": {path.name: path.read_bytes()}}


def moving_mean(t: np.ndarray, x: np.ndarray, window_s: float = 1.0) -> np.ndarray:
    """Trailing mean of ``x`` over ``window_s`` at every sample (uniform ``t``)."""
    if not t.size:
        return x
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n = max(1, int(round(window_s / dt)))
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(1, x.size + 1)
    lo = np.maximum(0, k - n)
    return (c[k] - c[lo]) / (k - lo)


def run_case(case: dict) -> dict:
    """One closed-loop run of a campaign (module docstring); returns its measurements."""
    from wbc.sim.harness import trunk_tilt
    from wbc.sim.report import disturbance_onsets, speed_verdict, summarize
    from wbc.sim.run import SimRequest, build

    t_wall = time.perf_counter()
    if case.get("quiet", True):  # the controller's fallbacks are counted in the case, not printed
        import logging

        logging.getLogger("cursorial").setLevel(logging.ERROR)
    spec = case.get("spec")
    request = SimRequest(
        gait=case["gait"],
        robot=case["robot"],
        root=case["root"],
        profile=case["profile"],
        reference=_reference_path(case.get("reference")),
        controller=case["controller"],
        duration_s=case["duration_s"],
        velocity_noise=case.get("velocity_noise", 0.0),
        seed=int(case["seed"]),
        disturbances=(spec,) if spec else (),
    )
    setup = build(request)
    robot, sim = setup.robot, setup.sim
    slog = sim.run()
    summary = summarize(robot, slog, setup.controller, setup.profile, setup.duration_s, setup.source.touchdown_times(0))
    A = slog.arrays()
    t = A["t"]
    vx = np.array(
        [robot.state_map.to_mujoco(q, v)[1][robot.state_map.v_idx[0]] for q, v in zip(A["q"], A["v"], strict=True)]
    )
    out = {
        "status": slog.status,
        "fell": bool(slog.fell or slog.status.startswith("diverged")),
        "fall_time_s": slog.fall_time_s,
        "sim_time_s": float(t[-1]) if t.size else 0.0,
        "qp_failures": int(summary.get("qp_failures", 0)),
        "wall_s": round(time.perf_counter() - t_wall, 2),
    }
    criterion = case.get("criterion_speed_m_s")
    verdict = speed_verdict(robot, t, vx, (lambda s, c=criterion: c) if criterion is not None else setup.profile.speed)
    out["final_mean_speed_m_s"] = verdict.get("final_mean_speed_m_s")
    if case.get("baseline"):
        td = setup.source.touchdown_times(0)
        out.update(_baseline_measures(robot, t, vx, A, setup.profile.speed, td, case))
        return out
    onset = case["onset_s"]
    if slog.disturbances:
        felt = slog.disturbances[0]
        t_on = felt.get("applied_at_s")
        if spec.startswith("push"):
            t_on = (felt.get("felt") or {}).get("start_s")
        elif spec.split(":")[0] in ("step", "slope", "rough"):  # the first touch-down on the terrain
            t_on = next((t for t, _ in disturbance_onsets([felt])), None)
        onset = t_on if t_on is not None else onset
        out["felt"] = _felt_brief(felt)
    out["onset_s"] = onset
    after = t >= (onset if onset is not None else math.inf)
    tilt = np.array([trunk_tilt(robot, q) for q in A["q"][after]]) if after.any() else np.zeros((0, 2))
    out["max_abs_pitch_rad"] = float(np.abs(tilt[:, 0]).max()) if tilt.size else None
    out["max_abs_roll_rad"] = float(np.abs(tilt[:, 1]).max()) if tilt.size else None
    c = criterion if criterion is not None else float(setup.profile.speed(t[-1] if t.size else 0.0))
    tol = SPEED_TOLERANCE * abs(c)
    held_to_end = onset is not None and out["sim_time_s"] >= onset + case.get("watch_s", POST_ONSET_S) - 0.01
    out["survived"] = bool(
        not out["fell"]
        and held_to_end
        and out["final_mean_speed_m_s"] is not None
        and abs(out["final_mean_speed_m_s"] - c) <= tol
    )
    if out["survived"] and after.any():
        ma = moving_mean(t, vx)
        outside = np.flatnonzero(after & (np.abs(ma - c) > tol))
        out["recovery_time_s"] = 0.0 if not outside.size else float(t[outside[-1]] - onset)
    else:
        out["recovery_time_s"] = None
    return out


def _felt_brief(report: dict) -> dict:
    felt = report.get("felt") or {}
    if report["family"] == "push":
        return {
            k: felt.get(k)
            for k in ("start_s", "stride_phase_at_start", "felt_impulse_n_s", "felt_along_commanded_ratio")
        }
    if report["family"] in ("step", "slope", "rough"):
        return {k: felt.get(k) for k in ("count", "terrain_z_range_m", "max_abs_foot_minus_terrain_m")}
    return {k: v for k, v in felt.items() if not isinstance(v, list | dict)}


def _baseline_measures(robot, t, vx, A, speed_fn, touchdowns, case) -> dict:
    """When the undisturbed run is steady, its stride period, and the trunk's x along time."""
    setpoint = float(case["speed_m_s"])
    ma = moving_mean(t, vx)
    hold_from = case.get("hold_from_s", 0.0)
    tol = SPEED_TOLERANCE * abs(setpoint)
    final = float(vx[t >= t[-1] - 3.0].mean()) if t.size else float("nan")
    criterion = setpoint if abs(final - setpoint) <= tol else final
    tol_c = SPEED_TOLERANCE * abs(criterion)
    outside = np.flatnonzero((t >= hold_from) & (np.abs(ma - criterion) > tol_c))
    settle = float(t[outside[-1]]) if outside.size else hold_from
    watch = case.get("watch_s", POST_ONSET_S)
    steady = settle <= hold_from + SETTLE_MAX_S and t.size and t[-1] >= settle + watch - 0.01
    td = np.asarray([s for s in touchdowns if s >= max(settle, hold_from)])
    stride = float(np.median(np.diff(td))) if td.size > 2 and steady else None
    step = max(1, len(t) // 2000)
    return {
        "final_mean_speed_m_s": final,
        "criterion_speed_m_s": criterion,
        "criterion": "set-point" if criterion == setpoint else "undisturbed speed",
        "steady_from_s": settle,
        "stride_period_s": stride,
        "trunk_x_m": [t[::step].tolist(), A["q"][::step, 0].tolist()],
    }


# ----------------------------------------------------------------------------------------------
# the campaign (client side)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StressRequest:
    gait: str = "bound"
    robot: str = "pantograph"
    root: str = "planar"
    reference: str = "template"
    speed_m_s: float = 3.0
    controller: str = "qp"
    suite: str = "quick"
    seeds: int = 1
    families: tuple[str, ...] | None = None
    start: str = "flying"
    #: background white noise on the measured velocities (std), seeded per seed
    velocity_noise: float = 0.0
    #: how long each case runs after its disturbance's onset, and the baseline after it is steady (s)
    watch_s: float = POST_ONSET_S

    def validate(self) -> None:
        from wbc.sim.run import SimRequest

        # the gait (and whether template mode can run it) and the controller, as a run checks them
        SimRequest(gait=self.gait, reference=self.reference, controller=self.controller).validate()
        if self.suite not in SUITES:
            raise WbcError(choices_message("suite", self.suite, SUITES))
        if self.start not in STARTS:
            raise WbcError(choices_message("start", self.start, STARTS))
        if not (isinstance(self.seeds, int) and 1 <= self.seeds <= 100):
            raise WbcError(f"seeds must be a whole number from 1 to 100, got {self.seeds!r}")
        if not (math.isfinite(self.speed_m_s) and 0.0 < self.speed_m_s <= 20.0):
            raise WbcError(f"speed must be in (0, 20] m/s, got {self.speed_m_s!r}")
        if not (math.isfinite(self.watch_s) and MIN_WATCH_S <= self.watch_s <= 120.0):
            raise WbcError(f"watch must be from {MIN_WATCH_S:g} to 120 s after the onset, got {self.watch_s!r}")
        if not (math.isfinite(self.velocity_noise) and self.velocity_noise >= 0.0):
            raise WbcError(f"velocity noise must be a standard deviation >= 0, got {self.velocity_noise!r}")
        for name in self.families or ():
            if name not in FAMILIES:
                raise WbcError(choices_message("stress family", name, FAMILIES))

    @property
    def profile(self) -> str:
        return f"flying:{self.speed_m_s:g}" if self.start == "flying" else f"const:{self.speed_m_s:g}"

    def hold_from_s(self) -> float:
        """When the set-point reaches the speed (s)."""
        if self.start == "flying":
            return 0.0
        from ocp.templates.scenario import PAPER_ACCEL_M_S2

        return 10.0 + self.speed_m_s / PAPER_ACCEL_M_S2


def onset_s(baseline: dict, seed: int, family: str) -> float:
    """The disturbance's onset for a seed: 1 s after the baseline is steady (at least 2 s in), plus a
    seed's share of a stride (pushes: whole strides, their phase does the rest)."""
    t0 = max(baseline["steady_from_s"] + 1.0, 2.0)
    stride = baseline.get("stride_period_s") or 0.3
    if family == "push":
        return t0 + seed * stride
    return t0 + ((seed * GOLDEN) % 1.0) * stride


def x_at(baseline: dict, t: float) -> float:
    ts, xs = baseline["trunk_x_m"]
    return float(np.interp(t, ts, xs))


def plan_chains(request: StressRequest, robot) -> tuple[list[Chain], list[dict]]:
    """Every chain of the campaign, and the families left out (with the reason)."""
    chains, skipped = [], []
    names = request.families or tuple(FAMILIES)
    bisect = 1 if request.suite == "quick" else 3
    phases = (0.0, 0.5) if request.suite == "quick" else (0.0, 0.25, 0.5, 0.75)
    for name in names:
        fam = FAMILIES[name]
        if not fam.applies(robot):
            skipped.append({"family": name, "why": f"{robot.name} has {robot.actuation.kind} actuators"})
            continue
        ladder = fam.magnitudes(robot, request.suite)
        for direction in fam.directions_for(robot, request.suite):
            for phase in phases if name == "push" else (None,):
                for seed in range(request.seeds):
                    chains.append(Chain(fam, direction, phase, seed, ladder, fam.nominal_for(robot), bisect))
    return chains, skipped


def run_campaign(request: StressRequest, executor, on_case: Callable[[dict], None] | None = None) -> dict:
    """Baselines, then every chain through ``executor``; the campaign's record (``stress.json``)."""
    import robots

    request.validate()
    robot = robots.load(request.robot, request.root)
    payload = reference_payload(request.reference)
    base_case = {
        "gait": request.gait,
        "robot": request.robot,
        "root": request.root,
        "profile": request.profile,
        "reference": payload,
        "controller": request.controller,
        "velocity_noise": request.velocity_noise,
        "speed_m_s": request.speed_m_s,
        "hold_from_s": request.hold_from_s(),
        "watch_s": request.watch_s,
    }
    t_wall = time.perf_counter()
    baseline_duration = request.hold_from_s() + SETTLE_MAX_S + request.watch_s
    futures = {
        executor.submit(run_case, {**base_case, "baseline": True, "seed": s, "duration_s": baseline_duration}): s
        for s in range(request.seeds)
    }
    baselines: dict[int, dict] = {}
    for fut in futures:
        baselines[futures[fut]] = fut.result()
    record = {
        "schema": SCHEMA,
        "request": {**{k: getattr(request, k) for k in request.__dataclass_fields__}, "profile": request.profile},
        "robot_mass_kg": robot.mass_kg,
        "baselines": [{k: v for k, v in b.items() if k != "trunk_x_m"} | {"seed": s} for s, b in baselines.items()],
        "ladders": {c.family.name: list(c.ladder) for c in plan_chains(request, robot)[0]},
        "post_onset_s": request.watch_s,
        "speed_tolerance": SPEED_TOLERANCE,
        "cases": [],
        "skipped": [],
    }
    failed = [(s, b) for s, b in baselines.items() if b["fell"] or b.get("stride_period_s") is None]
    chains, skipped = plan_chains(request, robot)
    record["skipped"] = skipped
    if failed:
        s, b = failed[0]
        why = b["status"] if b["fell"] else "no steady stride in the undisturbed run"
        record["baseline_failed"] = f"seed {s}: {why}"
        record["largest_survived"] = {}
        record["wall_s"] = round(time.perf_counter() - t_wall, 1)
        return record
    criterion = {s: b["criterion_speed_m_s"] for s, b in baselines.items()}
    record["criterion"] = sorted({b["criterion"] for b in baselines.values()})

    def case_of(chain: Chain, magnitude: float) -> dict:
        b = baselines[chain.seed]
        t_on = onset_s(b, chain.seed, chain.family.name)
        x_on = x_at(b, t_on) + 0.3
        dist = make_disturbance(chain.family.name, magnitude, chain.direction, t_on, x_on, chain.seed, chain.phase)
        return {
            **base_case,
            "seed": chain.seed,
            "spec": dist.spec(),
            "onset_s": t_on,
            "x_onset_m": x_on,
            "duration_s": t_on + request.watch_s + (b.get("stride_period_s") or 0.3) + 0.5,
            "criterion_speed_m_s": criterion[chain.seed],
        }

    running = {}

    def submit(chain: Chain) -> None:
        m = chain.next_magnitude()
        if m is None:
            return
        case = case_of(chain, m)
        running[executor.submit(run_case, case)] = (chain, m, case)

    for chain in chains:
        submit(chain)
    try:
        while running:
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                chain, m, case = running.pop(fut)
                result = fut.result()
                chain.record(m, result["survived"])
                row = {
                    "family": chain.family.name,
                    "direction": chain.direction,
                    "magnitude": m,
                    "phase": chain.phase,
                    "seed": chain.seed,
                    "spec": case["spec"],
                    **{k: v for k, v in result.items() if k != "trunk_x_m"},
                }
                record["cases"].append(row)
                if on_case is not None:
                    on_case(row)
                submit(chain)
    except KeyboardInterrupt:
        for fut in running:
            fut.cancel()
        record["interrupted"] = True
    record["largest_survived"] = summarise(chains)
    record["wall_s"] = round(time.perf_counter() - t_wall, 1)
    return record


def summarise(chains: list[Chain]) -> dict:
    """Per family and direction: the smallest over seeds and phases of the chains' largest survived
    magnitude (None when some chain failed at its first rung and at every bisection below it)."""
    out: dict[str, dict] = {}
    groups: dict[tuple[str, str], list[Chain]] = {}
    for c in chains:
        groups.setdefault((c.family.name, c.direction), []).append(c)
    for (name, direction), group in groups.items():
        fam = FAMILIES[name]
        lows = [c.largest_survived for c in group]
        highs = [c.first_failed for c in group if c.first_failed is not None]
        entry = {
            "largest_survived": None if any(x is None for x in lows) or not lows else min(lows),
            "first_failed": min(highs) if highs else None,
            "survived_whole_ladder": not highs,
            "chains": len(group),
            "cases": sum(len(c.tried) for c in group),
            "unit": fam.unit,
            "more_severe": fam.more_severe,
        }
        out.setdefault(name, {})[direction or "-"] = entry
    return out


# ----------------------------------------------------------------------------------------------
# outputs
# ----------------------------------------------------------------------------------------------


def _value(family: str, magnitude: float | None, mass_kg: float | None = None) -> str:
    if magnitude is None:
        return "-"
    if family == "push" and mass_kg:
        return f"{magnitude:.3g} ({magnitude / mass_kg:.2f} m/s)"
    return f"{magnitude:.3g}"


def table_markdown(record: dict) -> str:
    req = record["request"]
    lines = [
        f"# Stress: {req['gait']} of {req['robot']} ({req['root']} root), {req['reference']} reference, "
        f"{req['speed_m_s']:g} m/s, {req['suite']} suite, {req['seeds']} seed(s)",
        "",
        f"Survived: no fall within {record['post_onset_s']:g} s of the onset and the last 3 s mean speed "
        f"within {100 * record['speed_tolerance']:g} % of the criterion speed "
        f"({', '.join(record.get('criterion', [])) or '-'}).",
        "",
    ]
    nan = float("nan")
    for b in record["baselines"]:
        lines.append(
            f"- undisturbed, seed {b['seed']}: {b['status']}, final speed {b.get('final_mean_speed_m_s', nan):.2f} "
            f"m/s, steady from {b.get('steady_from_s', nan):.1f} s, stride {b.get('stride_period_s') or nan:.3f} s"
        )
    if record.get("baseline_failed"):
        lines += ["", f"**Not measured: the undisturbed run does not hold ({record['baseline_failed']}).**"]
    lines += [
        "",
        "| family | direction | largest survived | first failed | unit | cases |",
        "|---|---|---|---|---|---|",
    ]
    for name, dirs in record.get("largest_survived", {}).items():
        for direction, e in dirs.items():
            mass = record.get("robot_mass_kg")
            if e["largest_survived"] is None and e["first_failed"] is not None:
                below = "<" if e["more_severe"] == "higher" else ">"
                largest = f"none ({below} {_value(name, e['first_failed'], mass)})"
            else:
                largest = _value(name, e["largest_survived"], mass)
            largest += " (whole ladder)" if e["survived_whole_ladder"] else ""
            lines.append(
                f"| {name} | {direction} | {largest} | {_value(name, e['first_failed'], mass)} | {e['unit']}"
                f"{' (lower is more severe)' if e['more_severe'] == 'lower' else ''} | {e['cases']} |"
            )
    for s in record.get("skipped", []):
        lines.append(f"| {s['family']} | - | not applicable | - | {s['why']} | 0 |")
    if record.get("interrupted"):
        lines += ["", "**Interrupted: the table covers the cases that finished.**"]
    lines += ["", f"{len(record['cases'])} cases, {record.get('wall_s', 0):g} s wall."]
    return "\n".join(lines) + "\n"


def plot_survival(record: dict, path: Path) -> None:
    """Survival against magnitude per family: every case (o survived, x not), one row per direction,
    phase and seed; the family's largest survived as a line."""
    import matplotlib
    import matplotlib.ticker

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(record.get("largest_survived", {}))
    if not names:
        names = ["(no cases)"]
    cols = 4
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.ravel()[len(names) :]:
        ax.axis("off")
    for ax, name in zip(axes.ravel(), names, strict=False):
        cases = [c for c in record["cases"] if c["family"] == name]
        labels = sorted({(c["direction"], c["phase"] if c["phase"] is not None else -1, c["seed"]) for c in cases})
        index = {lab: i for i, lab in enumerate(labels)}
        for c in cases:
            y = index[(c["direction"], c["phase"] if c["phase"] is not None else -1, c["seed"])]
            ax.plot(c["magnitude"], y, "o" if c["survived"] else "x", color="tab:green" if c["survived"] else "tab:red")
        for e in record["largest_survived"].get(name, {}).values():
            if e["largest_survived"] is not None:
                ax.axvline(e["largest_survived"], color="k", lw=0.6, ls="--")
        ax.set_yticks(range(len(labels)))
        ax.set_yticklabels([f"{d or '-'}{'' if p < 0 else f' ph{p:g}'} s{s}" for d, p, s in labels], fontsize=6)
        unit = next(iter(record["largest_survived"].get(name, {}).values()), {}).get("unit", "")
        ax.set_title(f"{name} [{unit}]", fontsize=9)
        if cases and min(c["magnitude"] for c in cases) > 0:
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(alpha=0.3)
    req = record["request"]
    fig.suptitle(
        f"survival: {req['gait']} {req['robot']} {req['root']} {req['reference']} {req['speed_m_s']:g} m/s "
        "(o survived, x fell or lost speed; -- largest survived)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_outputs(record: dict, out_dir: Path) -> list[Path]:
    """``stress.json``, ``table.md`` and ``survival.png``, each written whole or not at all."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [
        atomic_write_json(out_dir / "stress.json", record, indent=1),
        atomic_write_text(out_dir / "table.md", table_markdown(record)),
    ]
    with atomic_path(out_dir / "survival.png") as tmp:
        plot_survival(record, tmp)
    paths.append(out_dir / "survival.png")
    return paths
