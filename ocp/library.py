"""Gait libraries: one gait file per speed plus ``index.json``, solved through a ``concurrent.futures``
executor (local processes by default, a Dask distributed cluster when an address is given).

Order of work: the speeds are split into as many contiguous groups as there are workers; each group's
middle speed starts from the template, and from there each group walks outwards, every speed
warm-started from its solved neighbour (:func:`ocp.warmstart.neighbour_guess`, plus the neighbour's
IPOPT multipliers when both problems have the same structure: a primal-dual warm start), a
continuation in speed; a speed that fails from its neighbour is tried from its own start. Once every
chain has ended, each failed speed next to a solved one it was not tried from is retried from that
one, walking outwards until a retry fails (``retry_of`` in its entry: the first failure), so a group
whose seed failed still gets its speeds from the neighbouring group's solved end. Tasks
exchange gait files as bytes, so workers need no shared file system; the client writes every file
(atomically). Each solved speed passes :func:`ocp.gaitfile.check` before it is kept.

``index.json`` (schema ``cursorial.gait-library/1``)::

    {"schema": ..., "robot": "pantograph", "root": "planar", "gait": "bound", "objective": "smooth",
     "reference": "auto", "options": {"period": "fixed", "trunk_height_band_m": null, ...},
     "entries": [{"speed_m_s": 1.0, "file": "bound_1.000.npz", "status": "Solve_Succeeded",
                  "period_s": 0.28, "stride_length_m": 0.28, "iterations": 9, "wall_s": 0.4,
                  "start": "neighbour+multipliers", "warm_from_m_s": 1.5, ...}, ...]}

A speed IPOPT cannot solve (or whose gait fails the check) is listed with ``"file": null``, its
status and the error; no file is written. :func:`load_library` / :meth:`Library.gait` read it back.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocp import OcpError
from robots.files import atomic_write_bytes, atomic_write_json, check_output_folder

INDEX_SCHEMA = "cursorial.gait-library/1"
INDEX_FILE = "index.json"


#: the figures of :func:`ocp.energy.stride_energy` each entry of ``index.json`` carries
INDEX_ENERGY_KEYS = (
    "positive_work_j",
    "positive_work_vk_j",
    "supply_energy_j",
    "cost_of_transport",
    "positive_work_j_per_m",
    "supply_energy_j_per_m",
)

#: most speeds one library may hold (a step far too small for the range is an input error)
MAX_SPEEDS = 1000


def parse_speeds(text: str) -> list[float]:
    """``"1:5:0.5"`` -> [1.0, 1.5, ..., 5.0] (start:stop:step, stop included); ``"1,3,5"`` a list.

    Every speed must lie in :data:`ocp.gait.SPEED_RANGE_M_S` (0, a gait in place, to 20 m/s), and
    there are at most :data:`MAX_SPEEDS`; anything else raises :class:`OcpError` naming the text."""
    from ocp.gait import SPEED_RANGE_M_S

    lo, hi = SPEED_RANGE_M_S

    def out_of_range(values) -> None:
        bad = [v for v in values if not (math.isfinite(v) and lo <= v <= hi)]
        if bad:
            raise OcpError(f"speeds {text!r}: {bad[0]:g} m/s out of range; valid: {lo:g} to {hi:g} m/s")

    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            out_of_range((start, stop))
            if not (math.isfinite(step) and step > 0) or stop < start:
                raise ValueError
            count = int(math.floor((stop - start) / step + 1e-9)) + 1
            speeds = [round(start + i * step, 9) for i in range(min(count, MAX_SPEEDS + 1))]
        else:
            speeds = [float(x) for x in text.split(",")]
    except ValueError:
        raise OcpError(
            f"speeds {text!r}: expected start:stop:step with step > 0 (e.g. 1:5:0.5) or a list 1,3,5"
        ) from None
    out_of_range(speeds)
    speeds = sorted({s + 0.0 for s in speeds})  # + 0.0: -0.0 is 0
    if len(speeds) > MAX_SPEEDS:
        raise OcpError(f"speeds {text!r}: more than {MAX_SPEEDS} speeds; take a larger step")
    return speeds


def check_out_dir(out_dir: str | os.PathLike) -> Path:
    """``out_dir`` as a folder a library can be written to, checked without creating anything
    (:func:`robots.files.check_output_folder`). Raises :class:`OcpError`."""
    return check_output_folder(out_dir, what="library folder", error=OcpError)


# ---------------------------------------------------------------------------------- worker side
_ROBOTS: dict[tuple[str, str], object] = {}


def _robot(name: str, root: str):
    import robots

    if (name, root) not in _ROBOTS:
        _ROBOTS[(name, root)] = robots.load(name, root)
    return _ROBOTS[(name, root)]


def gait_to_bytes(gait) -> bytes:
    from ocp import gaitfile

    with tempfile.TemporaryDirectory() as tmp:
        path = gaitfile.save(gait, Path(tmp) / "g.npz")
        return path.read_bytes()


def gait_from_bytes(blob: bytes, robot=None):
    from ocp import gaitfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "g.npz"
        path.write_bytes(blob)
        return gaitfile.load(path, robot)


def solve_speed(
    robot_name: str,
    root: str,
    gait: str,
    speed_m_s: float,
    reference: str,
    neighbour: tuple | None,
    options: dict | None = None,
    own_start: bool = True,
) -> dict:
    """One library entry (runs on a worker). ``neighbour``: (gait file bytes, multipliers) of a solved
    speed; ``options``: the OCP's objective, period and period bounds (:func:`ocp.gait.problem_options`);
    ``own_start`` False: the neighbour's start only (a continuation retry, whose own start already failed).
    Returns status, timings, the gait file as bytes and the multipliers."""
    from ocp import gaitfile
    from ocp.gait import generate, multipliers_of
    from ocp.problem import SolveError

    robot = _robot(robot_name, root)
    neighbour_gait, multipliers = None, None
    if neighbour is not None:
        neighbour_gait, multipliers = gait_from_bytes(neighbour[0], robot), neighbour[1]
    # the neighbour's solution first; if that start fails, the speed's own start (the template, or for
    # the energy objective the smooth optimum), so one bad neighbour does not fail the rest of a chain
    starts = [(neighbour_gait, multipliers), (None, None)] if neighbour_gait is not None else [(None, None)]
    if not own_start and neighbour_gait is not None:
        starts = starts[:1]
    failures: list[dict] = []
    for near, near_multipliers in starts:
        try:
            result = generate(
                robot,
                gait,
                speed_m_s,
                reference=reference,
                neighbour=near,
                multipliers=near_multipliers,
                **(options or {}),
            )
        except SolveError as exc:
            sol = exc.solution
            failures.append(
                {
                    "speed_m_s": speed_m_s,
                    "status": exc.status,
                    "iterations": sol.iterations if sol else None,
                    "wall_s": round(sol.wall_s, 4) if sol else None,
                    "start": sol.start if sol else None,
                    "error": str(exc),
                    "gait": None,
                }
            )
            continue
        s = result.solution
        bad = gaitfile.failures(gaitfile.check(result.gait, robot))
        if bad:
            failures.append(
                {
                    "speed_m_s": speed_m_s,
                    "status": "check_failed",
                    "iterations": s.iterations,
                    "wall_s": round(s.wall_s, 4),
                    "start": s.start,
                    "error": f"IPOPT {s.status} but the independent check fails: {bad}",
                    "gait": None,
                }
            )
            continue
        break
    else:
        last = failures[-1]
        if len(failures) > 1:  # both starts failed: the reason names each
            last["error"] = "; then ".join(f"from the {f['start']}: {f['error']}" for f in failures)
        return last
    entry = {
        "speed_m_s": speed_m_s,
        "period_s": result.gait.period_s,
        "stride_length_m": result.gait.stride_length_m,
        "status": s.status,
        "iterations": s.iterations,
        "wall_s": round(s.wall_s, 4),
        "build_s": round(s.build_s, 4),
        "start": s.start,
        "reference": result.gait.meta["reference"],
        "reference_note": result.gait.meta.get("reference_note", ""),
        "objective": result.gait.meta["cost"]["objective"],
        "period_mode": result.gait.meta["period"]["mode"],
        "limit_margin": result.gait.meta["limit_margin"],
        **{key: result.gait.meta["energy"][key] for key in INDEX_ENERGY_KEYS},
        "gait": (gait_to_bytes(result.gait), multipliers_of(s)),
    }
    if failures:  # solved from the speed's own start after the neighbour's start failed
        entry["fallback_from"] = f"{failures[0]['start']}: {failures[0]['error']}"
    return entry


# ---------------------------------------------------------------------------------- client side
@dataclass
class _Chain:
    """Speeds solved in order, each from the previous successful one (None: template start)."""

    speeds: list[float]
    anchor: tuple | None = None  # (gait file bytes, multipliers) of the last solved speed
    anchor_speed: float | None = None
    retry: bool = False  # a continuation retry: the neighbour's start only, stop at the first failure


def _continuations(speeds: list[float], solved: dict, tried: dict) -> list[_Chain]:
    """Retry chains for the failed speeds next to a solved one they were not tried from (a group whose
    seed failed leaves its speeds tried from their own starts only): from each such solved speed, the run
    of failed speeds beyond it, walked outwards, each from the last one solved. At most one chain per run
    and direction; a speed is never retried from the same neighbour twice, so the sweep ends."""
    chains = []
    for i, speed in enumerate(speeds):
        if speed not in solved:
            continue
        for step in (1, -1):
            run = []
            j = i + step
            while 0 <= j < len(speeds) and speeds[j] not in solved:
                run.append(speeds[j])
                j += step
            if run and speed not in tried.get(run[0], set()):
                chains.append(_Chain(run, solved[speed], speed, retry=True))
    return chains


def _plan(speeds: list[float], groups: int) -> list[tuple[_Chain, _Chain | None]]:
    """Contiguous groups, each seeded at its middle speed: (upward chain from the seed, downward
    chain that starts once the seed is solved)."""
    groups = max(1, min(groups, len(speeds)))
    bounds = np.linspace(0, len(speeds), groups + 1).round().astype(int)
    plan = []
    for g in range(groups):
        part = speeds[bounds[g] : bounds[g + 1]]
        mid = len(part) // 2
        down = _Chain(list(reversed(part[:mid]))) if mid > 0 else None
        plan.append((_Chain([part[mid], *part[mid + 1 :]]), down))
    return plan


def file_name(gait: str, speed_m_s: float) -> str:
    return f"{gait}_{speed_m_s:.3f}.npz"


def build_library(
    robot_name: str,
    root: str,
    gait: str,
    speeds: list[float],
    out_dir: str | os.PathLike,
    executor: Executor,
    workers: int = 2,
    reference: str = "auto",
    on_entry: Callable[[dict], None] | None = None,
    options: dict | None = None,
) -> dict:
    """Solve ``speeds`` through ``executor`` and write the library to ``out_dir`` (module docstring);
    ``options`` (objective, period, period_bounds, limit_margin, share_pairs) go to every solve."""
    from ocp.gait import check_speed, problem_options

    problem_options(gait, **(options or {}))  # validates the name and the options
    _robot(robot_name, root)  # validates robot and root on the client
    speeds = [check_speed(s) for s in speeds]
    out = check_out_dir(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OcpError(f"cannot create library folder {str(out)!r}: {exc.strerror}") from None
    waiting: dict[float, _Chain] = {}  # seed speed -> the downward chain that waits for it
    plan = _plan(list(speeds), workers)
    for up, down in plan:
        if down is not None:
            waiting[up.speeds[0]] = down
    entries: dict[float, dict] = {}
    solved: dict[float, tuple] = {}  # speed -> (gait file bytes, multipliers)
    tried: dict[float, set] = {}  # speed -> the neighbour speeds (None: its own start) it failed from
    running = {}

    def write_index(complete: bool) -> dict:
        index = {
            "schema": INDEX_SCHEMA,
            "robot": robot_name,
            "root": root,
            "gait": gait,
            "objective": (options or {}).get("objective", "smooth"),
            "reference": reference,
            # every option each speed was solved with (those not given: the OCP's defaults)
            "options": {k: list(v) if isinstance(v, tuple) else v for k, v in (options or {}).items()},
            "complete": complete,
            "entries": [entries[s] for s in sorted(entries)],
        }
        atomic_write_json(out / INDEX_FILE, index)
        return index

    def submit(chain: _Chain) -> None:
        if chain.retry:  # two retry chains may walk one run of failed speeds from its two ends
            while chain.speeds and chain.speeds[0] in solved:
                chain.speeds.pop(0)
            if not chain.speeds:
                return
        speed = chain.speeds.pop(0)
        own = not chain.retry
        fut = executor.submit(solve_speed, robot_name, root, gait, speed, reference, chain.anchor, options, own)
        running[fut] = (chain, speed)

    def record(chain: _Chain, speed: float, res: dict) -> bool:
        """Keep one finished speed; True if it solved."""
        blob = res.pop("gait", None)
        res["warm_from_m_s"] = chain.anchor_speed
        earlier = entries.get(speed)
        if blob is None and speed in solved:  # the other end's retry solved it meanwhile: keep that one
            return False
        if blob is not None:
            path = out / file_name(gait, speed)
            atomic_write_bytes(path, blob[0])
            res["file"] = path.name
            chain.anchor, chain.anchor_speed = blob, speed
            solved[speed] = blob
        else:
            res["file"] = None
            failed_from = tried.setdefault(speed, set())
            failed_from.add(chain.anchor_speed)
            if not chain.retry:
                failed_from.add(None)
        if earlier is not None and earlier.get("file") is None:  # a continuation retry of a failed speed
            res["retry_of"] = earlier.get("error", earlier.get("status"))
            if blob is None:
                res["error"] = (
                    f"{earlier.get('error')}; then from the {chain.anchor_speed:g} m/s neighbour: {res.get('error')}"
                )
        entries[speed] = res
        write_index(complete=False)  # a sweep cut short still leaves its finished speeds
        if on_entry is not None:
            on_entry(res)
        return blob is not None

    for up, _ in plan:
        submit(up)
    while True:
        while running:
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                chain, speed = running.pop(fut)
                try:
                    res = fut.result()
                except Exception as exc:  # a worker's crash is recorded for its speed, the sweep goes on
                    res = {"speed_m_s": speed, "status": "error", "error": f"{type(exc).__name__}: {exc}", "gait": None}
                ok = record(chain, speed, res)
                follower = waiting.pop(speed, None)
                if follower is not None:
                    if ok:
                        follower.anchor, follower.anchor_speed = solved[speed], speed
                    submit(follower)
                if chain.retry and not ok:
                    chain.speeds.clear()  # a retry chain stops at its first failure
                if chain.speeds:
                    submit(chain)
        retries = _continuations(list(speeds), solved, tried)
        if not retries:
            break
        for chain in retries:
            submit(chain)
    return write_index(complete=True)


@dataclass(frozen=True)
class Library:
    """A loaded library: its index and directory."""

    directory: Path
    index: dict

    @property
    def speeds(self) -> list[float]:
        return [e["speed_m_s"] for e in self.index["entries"] if e.get("file")]

    def gait(self, speed_m_s: float, robot=None, gait: str | None = None):
        """The gait file of the solved speed nearest to ``speed_m_s`` (validated on load, with
        ``robot`` and ``gait`` as :func:`ocp.gaitfile.load` takes them)."""
        from ocp import gaitfile

        solved = [e for e in self.index["entries"] if e.get("file")]
        if not solved:
            raise OcpError(f"{self.directory}: the library holds no solved gait")
        entry = min(solved, key=lambda e: abs(e["speed_m_s"] - speed_m_s))
        return gaitfile.load(self.directory / entry["file"], robot, gait)


def load_library(directory: str | os.PathLike) -> Library:
    """Read ``index.json`` of a library directory."""
    directory = Path(directory)
    path = directory / INDEX_FILE
    if not path.is_file():
        raise OcpError(f"{directory}: no {INDEX_FILE}; not a gait library")
    try:
        index = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise OcpError(f"{path}: not JSON ({exc})") from None
    if index.get("schema") != INDEX_SCHEMA:
        raise OcpError(f"{path}: schema {index.get('schema')!r}; valid choices: {INDEX_SCHEMA}")
    return Library(directory, index)


def make_executor(
    workers: int, scheduler: str | None = None, timeout_s: float = 20.0
) -> tuple[Executor, Callable[[], None]]:
    """A local process pool, or the executor of a Dask cluster at ``scheduler``; and its closer."""
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise OcpError("--scheduler needs Dask: pip install 'cursorial[dask]' (dask[distributed])") from None
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s")
        except OSError as exc:
            raise OcpError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
        return client.get_executor(), client.close
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if workers < 1:
        raise OcpError(f"workers must be >= 1, got {workers}")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
    return pool, pool.shutdown


__all__ = [
    "INDEX_SCHEMA",
    "Library",
    "build_library",
    "check_out_dir",
    "load_library",
    "make_executor",
    "parse_speeds",
    "solve_speed",
]
