"""``report.md`` of ``cursorial demo`` / ``cursorial compare`` and the one-screen summary.

The report embeds the comparison's PNGs by links relative to the report, so the folder can be moved
or published as it is; every number in it is also in the ``compare.json`` beside each gait.
"""

from __future__ import annotations

import os
from pathlib import Path

from cursorial.compare import DEVIATION_DEFINITION, GaitRun, headline, table
from robots.files import atomic_write_text


def _rel(path: Path, base: Path) -> str:
    return Path(os.path.relpath(Path(path), Path(base))).as_posix()


def _closed_loop_line(run: GaitRun) -> str:
    s = run.sim_summary
    if s is None:
        return run.status.get("closed loop", "not run")
    if s.get("fell"):
        verdict = f"**did not stay up: {s['status']}**"
    else:
        verdict = f"{s['status']} ({s.get('sim_time_s', 0):.1f} s simulated)"
    prof = next((p for p in run.profiles if p.source == "closed loop"), None)
    if prof is not None:
        spans = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in prof.notes.get("strides", []))
        verdict += f"; compared over the last {prof.strides_averaged} complete strides ({spans})"
    else:
        verdict += "; no complete stride to compare"
    return verdict


def gait_section(run: GaitRun, base: Path) -> str:
    lines = [f"## {run.gait.capitalize()} at {run.speed_m_s:g} m/s ({run.robot}, {run.root} root)", ""]
    for src in ("template", "ocp", "closed loop"):
        if src == "closed loop":
            text = _closed_loop_line(run)
        else:
            text = run.status.get(src, "not run")
        lines.append(f"- **{src}**: {text}")
    tnotes = run.notes.get("template", {})
    for key in ("template", "fitted_template"):
        if key in tnotes:
            lines.append(f"  - template: {tnotes[key]}")
    lines.append("")
    if run.result is None:
        lines += ["Nothing to compare for this gait.", ""]
        return "\n".join(lines)
    for name, title in (
        ("stride", "CoM height, pitch, forward speed, power"),
        ("forces", "ground forces per foot"),
        ("footfalls", "stance per foot"),
    ):
        if name in run.files:
            lines.append(f"![{run.gait}: {title}]({_rel(run.files[name], base)})")
    if "sim_plots" in run.files:
        lines.append(f"\nClosed-loop run: [plots]({_rel(run.files['sim_plots'], base)})")
    lines += ["", table(run.result)]
    if "compare" in run.files:
        lines.append(f"All numbers: [{_rel(run.files['compare'], base)}]({_rel(run.files['compare'], base)}).")
    lines.append("")
    return "\n".join(lines)


NOTES = f"""## Definitions
- Each source is one stride on a grid of phase cells (phase 0 = touch-down of FL); every signal is
  the exact cell mean of its zero-order-hold samples, so integrals over the grid equal integrals over
  the source's own time base.
- Closed loop: strides between touch-downs of FL after a settling time, each resampled to the grid,
  the last few averaged; foot forces are MuJoCo's measured ground reactions.
- Vertical impulse ratio: the integral over one stride of the sum of vertical ground forces divided
  by m g T (1 for a periodic stride of a body of mass m).
- Work: sum over actuators of u * sdot (cylinder force times rod speed); positive work sums
  max(u_i sdot_i, 0); the hydraulic power proxy is sum |u_i sdot_i| (mechanical power the valves
  must handle, in either direction); the constant-pressure supply proxy is sum F_stall,i |sdot_i|
  (p_supply times chamber area times rod speed: what a fixed-pressure supply delivers with no
  regeneration). Cost of transport = positive work per stride / (m g stride length).
- The template has no actuators: its "work" is the leg power into the body, F_ground . v_hip minus hip
  torque times pitch rate, summed over legs.
- {DEVIATION_DEFINITION}
"""


def write_report(out: Path, runs: list[GaitRun], title: str, timings: dict | None = None) -> Path:
    """Write ``out/report.md`` for ``runs`` (paths in ``run.files`` must lie under ``out``)."""
    out = Path(out)
    lines = [f"# {title}", ""]
    if timings:
        total = timings.get("total_s")
        stages = ", ".join(f"{k} {v:.0f} s" for k, v in timings.items() if k != "total_s")
        lines += [f"Wall time {total:.0f} s ({stages}).", ""]
    lines += [
        "| gait | " + " | ".join(("impulse ratio template", "OCP", "closed loop")) + " | closed-loop run |",
        "| --- | --- | --- | --- | --- |",
    ]
    for run in runs:
        h = headline(run)
        cells = [h.get(f"impulse_ratio_{k}") for k in ("template", "ocp", "closed_loop")]
        fell = (run.sim_summary or {}).get("status", run.status.get("closed loop", "not run"))
        lines.append(
            f"| {run.gait} {run.speed_m_s:g} m/s | "
            + " | ".join("n/a" if c is None else f"{c:.4f}" for c in cells)
            + f" | {fell} |"
        )
    lines.append("")
    for run in runs:
        lines.append(gait_section(run, out))
    lines.append(NOTES)
    return atomic_write_text(out / "report.md", "\n".join(lines))


def summary_screen(runs: list[GaitRun], out: Path, wall_s: float, title: str = "cursorial demo") -> str:
    """The one-screen summary printed at the end of the demo (and of compare)."""
    lines = [f"{title}: {', '.join(r.gait for r in runs)} in {wall_s:.0f} s -> {out / 'report.md'}"]
    for run in runs:
        h = headline(run)
        lines.append(f"  {run.gait} {run.speed_m_s:g} m/s")
        for src in ("template", "ocp"):
            lines.append(f"    {src:<12} {run.status.get(src, 'not run')}")
        lines.append(f"    {'closed loop':<12} {_closed_loop_line(run).replace('**', '')}")
        if h:
            ratios = "  ".join(
                f"{k[14:].replace('_', ' ')} {v:.4f}" for k, v in h.items() if k.startswith("impulse_ratio_")
            )
            lines.append(f"    impulse/(m g T): {ratios}")
            for pair in ("template_vs_ocp", "ocp_vs_closed_loop"):
                if f"{pair}_com_height_shape" in h:
                    lines.append(
                        f"    {pair.replace('_', ' ')} (normalised RMS): CoM height {h[f'{pair}_com_height_shape']} "
                        f"(means removed; mean offset {h[f'{pair}_com_height_mean_offset_m']:+.3f} m), pitch "
                        f"{h[f'{pair}_pitch']}, speed {h[f'{pair}_forward_speed']}, vertical force "
                        f"{h[f'{pair}_vertical_force']}"
                    )
    return "\n".join(lines)
