"""``cursorial bench --peers DIR``: this project against the peers, measured in the same run.

``DIR`` is what the peers' ``run_all.sh DIR`` builds: one venv per peer (``venv_croc``,
``venv_placo``, ``venv_tsid``: each pins its own Pinocchio), the peers' benchmark scripts in
``DIR/scripts`` and the mesh-free solo12 they load from ``DIR/robots``. Each peer's script runs in
its own venv as a subprocess (its own figures come back as the JSON it writes); nothing of theirs
is imported here.

The machine is shared and an absolute time moves by 1.5-2.5x from one run to the next, so the
cases are interleaved, round after round (this project's WBC step, TSID, placo, this project's two
OCP solves, Crocoddyl), and each ratio is taken within a round; the reported ratio is the median
of the rounds'. A peer whose venv is missing is reported as missing and its ratios are ``None``;
the other cases still run.

Scenarios: the WBC step is solo12, free root, four point contacts, friction 0.7 (placo, TSID) or
the robot's (this project: a pyramid inscribed in the cone), the trunk swaying ±2 cm in height at
1 Hz and ±0.1 rad in roll at 0.5 Hz, 1 ms steps (:func:`wbc.bench.stance_sway_step`). The OCPs are
each project's own: Crocoddyl's FDDP on its solo12 bounding problem (62 nodes, cold start), this
project's periodic stride with flight phases and hard limits (:func:`ocp.bench.solve_case`).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from robots.errors import CursorialError

#: the fewest rounds a comparison takes (one round's ratio is one sample of a loaded machine)
MIN_ROUNDS = 3
#: the longest one peer's script may run (s)
PEER_TIMEOUT_S = 900.0


@dataclass(frozen=True)
class Peer:
    """One peer's benchmark: its venv and script in ``DIR``, its arguments, and what of its JSON
    (``{"meta": ..., "results": [rows]}``) the comparison reads."""

    venv: str
    script: str
    args: tuple[str, ...]
    #: the peer's JSON -> its figures for one round (times in microseconds or seconds, as named)
    figures: Callable[[dict], dict]


def _row(doc: dict, **match) -> dict:
    for row in doc["results"]:
        if all(row.get(k) == v for k, v in match.items()):
            return row
    raise KeyError(f"no result row with {match}")


def _tsid(doc: dict) -> dict:
    row = _row(doc, scenario="stance4")
    return {
        "step_median_us": row["step_median_us"],
        "step_p99_us": row["step_p99_us"],
        "qp_only_median_us": row["qp_only_median_us"],
        "variables": row["nVar"],
        "fails": row["fails"],
    }


def _placo(doc: dict) -> dict:
    row = _row(doc, scenario="stance4")
    return {
        "step_median_us": row["step_median_us"],
        "step_p99_us": row["step_p99_us"],
        "solve_median_us": row["solve_median_us"],
        "variables": row["n_variables"],
        "fails": row["fails"],
    }


def _crocoddyl(doc: dict) -> dict:
    out = {}
    for solver, key in (("crocoddyl.FDDP", "fddp"), ("mim_solvers.SQP", "sqp")):
        try:
            row = _row(doc, gait="bounding", solver=solver)
        except KeyError:
            continue
        out[key] = {
            "solve_s": row["t_solve_median_ms"] / 1e3,
            "iterations": row["iters"],
            "ms_per_iteration": row["ms_per_iter"],
            "build_s": row["t_build_median_ms"] / 1e3,
            "nodes": row["nodes"],
            "converged": all(row["converged"]),
        }
    return out


#: the peers, in the order a round runs them after this project's WBC step
PEERS: dict[str, Peer] = {
    "tsid": Peer("venv_tsid", "bench_tsid_solo12.py", ("--steps", "1000"), _tsid),
    "placo": Peer("venv_placo", "bench_placo_solo12.py", ("--steps", "1000"), _placo),
    "crocoddyl": Peer("venv_croc", "bench_crocoddyl_solo12.py", ("--reps", "1", "--nthreads", "1"), _crocoddyl),
}


def _own_wbc(quick: bool) -> dict:
    from wbc.bench import stance_sway_step

    return stance_sway_step(steps=300 if quick else 1000)


def _own_ocp(robot: str, root: str, gait: str, speed: float) -> Callable[[bool], dict]:
    def case(quick: bool) -> dict:
        from ocp.bench import solve_case

        return solve_case(robot, root, gait, speed)

    return case


#: this project's cases: name -> (quick -> figures)
OWN: dict[str, Callable[[bool], dict]] = {
    "wbc_step_solo12_stance_sway": _own_wbc,
    "ocp_solo12_free_bound_1": _own_ocp("solo12", "free", "bound", 1.0),
    "ocp_pantograph_planar_gallop_3": _own_ocp("pantograph", "planar", "gallop", 3.0),
}

#: one round, in order: ("own", case) or ("peer", name)
ROUND = (
    ("own", "wbc_step_solo12_stance_sway"),
    ("peer", "tsid"),
    ("peer", "placo"),
    ("own", "ocp_solo12_free_bound_1"),
    ("own", "ocp_pantograph_planar_gallop_3"),
    ("peer", "crocoddyl"),
)

#: the same-run ratios: name -> (own case, own figure, peer, peer's figure as a path)
RATIOS: dict[str, tuple[str, str, str, tuple[str, ...]]] = {
    "wbc_step_over_tsid": ("wbc_step_solo12_stance_sway", "step_median_us", "tsid", ("step_median_us",)),
    "wbc_step_over_placo": ("wbc_step_solo12_stance_sway", "step_median_us", "placo", ("step_median_us",)),
    "ocp_solo12_free_bound_over_fddp": ("ocp_solo12_free_bound_1", "solve_wall_s", "crocoddyl", ("fddp", "solve_s")),
    "ocp_pantograph_gallop_over_fddp": (
        "ocp_pantograph_planar_gallop_3",
        "solve_wall_s",
        "crocoddyl",
        ("fddp", "solve_s"),
    ),
    # the same solves with the NLP's derivatives compiled (ocp.problem.compiled_nlp: the default solve uses
    # them when the cache holds them, "derivatives" says which it measured) and in CasADi's virtual machine
    "ocp_solo12_free_bound_compiled_over_fddp": (
        "ocp_solo12_free_bound_1",
        "compiled_solve_wall_s",
        "crocoddyl",
        ("fddp", "solve_s"),
    ),
    "ocp_pantograph_gallop_compiled_over_fddp": (
        "ocp_pantograph_planar_gallop_3",
        "compiled_solve_wall_s",
        "crocoddyl",
        ("fddp", "solve_s"),
    ),
    "ocp_solo12_free_bound_vm_over_fddp": (
        "ocp_solo12_free_bound_1",
        "vm_solve_wall_s",
        "crocoddyl",
        ("fddp", "solve_s"),
    ),
    "ocp_pantograph_gallop_vm_over_fddp": (
        "ocp_pantograph_planar_gallop_3",
        "vm_solve_wall_s",
        "crocoddyl",
        ("fddp", "solve_s"),
    ),
}


def check_dir(path: Path) -> dict[str, str]:
    """The peers ``path`` lacks, each with why (an empty dict: all there). Raises when ``path`` is
    not a peers folder at all (no such folder, or none of the venvs and scripts)."""
    path = Path(path)
    if not path.is_dir():
        raise CursorialError(f"peers folder {str(path)!r} does not exist; build it with the peers' run_all.sh DIR")
    missing, present = {}, []
    for name, peer in PEERS.items():
        python, script = path / peer.venv / "bin" / "python", path / "scripts" / peer.script
        if not python.exists():
            missing[name] = f"no {peer.venv}/bin/python in the peers folder (run_all.sh DIR builds it)"
        elif not script.is_file():
            missing[name] = f"no scripts/{peer.script} in the peers folder (run_all.sh DIR copies it)"
        else:
            present.append(name)
    if not present:
        raise CursorialError(
            f"peers folder {str(path)!r} holds none of the peers' venvs and scripts "
            f"({', '.join(p.venv for p in PEERS.values())}); build it with the peers' run_all.sh DIR"
        )
    return missing


def run_peer(path: Path, name: str) -> dict:
    """One run of peer ``name``'s script in its own venv: its figures, the wall time of the whole
    subprocess, or the error it ended with."""
    peer = PEERS[name]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    with tempfile.TemporaryDirectory(prefix="cursorial-peer-") as tmp:
        out = Path(tmp) / "result.json"
        cmd = [str(path / peer.venv / "bin" / "python"), str(path / "scripts" / peer.script), *peer.args]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                [*cmd, "--json", str(out)],
                cwd=path,
                env=env,
                capture_output=True,
                text=True,
                timeout=PEER_TIMEOUT_S,
            )
        except subprocess.TimeoutExpired:
            return {"error": f"timed out after {PEER_TIMEOUT_S:g} s"}
        wall = time.perf_counter() - t0
        if proc.returncode != 0 or not out.exists():
            last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            return {"error": f"exit {proc.returncode}: {last}"}
        doc = json.loads(out.read_text())
    try:
        figures = peer.figures(doc)
    except KeyError as exc:
        return {"error": f"unexpected JSON from {peer.script}: {exc}"}
    figures["subprocess_wall_s"] = round(wall, 3)
    figures["meta"] = doc.get("meta", {})
    return figures


def _get(figures: dict | None, path: tuple[str, ...]) -> float | None:
    value = figures
    for key in path:
        if not isinstance(value, dict) or key not in value:
            return None
        value = value[key]
    return float(value) if isinstance(value, int | float) else None


def _median(values: list) -> float | None:
    values = [v for v in values if v is not None]
    return float(statistics.median(values)) if values else None


def compare(path: Path, rounds: int = MIN_ROUNDS, quick: bool = False, progress=None) -> dict:
    """The interleaved comparison (``rounds`` rounds of :data:`ROUND`): per round every case's
    figures and the ratios of :data:`RATIOS`; each ratio's median over the rounds."""
    if not (isinstance(rounds, int) and rounds >= MIN_ROUNDS):
        raise CursorialError(f"rounds must be a whole number >= {MIN_ROUNDS}, got {rounds!r}")
    path = Path(path).resolve()
    missing = check_dir(path)
    say = progress or (lambda text: print(text, file=sys.stderr, flush=True))
    per_round: list[dict] = []
    for r in range(rounds):
        results: dict[str, dict] = {}
        for kind, name in ROUND:
            if kind == "peer" and name in missing:
                continue
            say(f"peers: round {r + 1}/{rounds}: {name}")
            results[name] = OWN[name](quick) if kind == "own" else run_peer(path, name)
        ratios = {}
        for key, (own, own_key, peer, peer_path) in RATIOS.items():
            a, b = _get(results.get(own), (own_key,)), _get(results.get(peer), peer_path)
            ratios[key] = round(a / b, 4) if a is not None and b else None
        per_round.append({"results": results, "ratios": ratios})
    out: dict = {}
    for key in RATIOS:
        out[key] = _median([rnd["ratios"][key] for rnd in per_round])
    out["per_round_ratios"] = {key: [rnd["ratios"][key] for rnd in per_round] for key in RATIOS}
    out["medians"] = _figure_medians(per_round)
    # what each OCP case's default solve measured, per round ("compiled" when the cache held its library)
    out["derivatives_per_round"] = {
        name: [rnd["results"].get(name, {}).get("derivatives") for rnd in per_round]
        for kind, name in ROUND
        if kind == "own" and any("derivatives" in rnd["results"].get(name, {}) for rnd in per_round)
    }
    out["missing"] = missing
    out["rounds"] = rounds
    out["order"] = [name for _, name in ROUND]
    out["per_round"] = [rnd["results"] for rnd in per_round]
    return out


def _figure_medians(per_round: list[dict]) -> dict:
    """Each case's numeric figures (one level of nesting) as medians over the rounds."""
    out: dict[str, dict] = {}
    names = [name for _, name in ROUND]
    for name in names:
        rows = [rnd["results"][name] for rnd in per_round if name in rnd["results"]]
        rows = [row for row in rows if "error" not in row]
        if not rows:
            continue
        med: dict = {}
        for key, value in rows[0].items():
            if isinstance(value, bool) or key == "meta":
                continue
            if isinstance(value, int | float):
                med[key] = _median([_get(row, (key,)) for row in rows])
            elif isinstance(value, dict):
                sub = {
                    k: _median([_get(row, (key, k)) for row in rows])
                    for k, v in value.items()
                    if isinstance(v, int | float) and not isinstance(v, bool)
                }
                if sub:
                    med[key] = sub
        out[name] = med
    return out
