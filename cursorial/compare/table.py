"""The Markdown table of a comparison (``table.md``, and the body of ``report.md``)."""

from __future__ import annotations

from collections.abc import Callable


def _f(x, fmt: str = ".3g") -> str:
    return "n/a" if x is None else format(x, fmt)


def table(result: dict) -> str:
    """A Markdown table of the key metrics, one column per source."""
    ms = result["metrics"]
    names = list(ms)
    rows: list[tuple[str, Callable[[dict], str]]] = [
        ("strides averaged", lambda m: str(m["strides_averaged"])),
        ("stride period (s)", lambda m: _f(m["period_s"], ".4f")),
        ("stride frequency (Hz)", lambda m: _f(m["stride_frequency_hz"], ".3f")),
        ("stride length (m)", lambda m: _f(m["stride_length_m"], ".4f")),
        ("mean speed (m/s)", lambda m: _f(m["mean_speed_m_s"], ".3f")),
        (
            "CoM height mean / range (m)",
            lambda m: f"{m['com_height_m']['mean']:.3f} / {m['com_height_m']['max'] - m['com_height_m']['min']:.3f}",
        ),
        ("pitch min / max (rad)", lambda m: f"{m['pitch_rad']['min']:.3f} / {m['pitch_rad']['max']:.3f}"),
        (
            "forward speed min / max (m/s)",
            lambda m: f"{m['forward_speed_m_s']['min']:.2f} / {m['forward_speed_m_s']['max']:.2f}",
        ),
        ("stance FL FR HL HR (ms)", lambda m: " ".join(_stance_ms(m["stance"][n]) for n in m["stance"])),
        ("flight phases (ms)", lambda m: " ".join(f"{1e3 * x:.0f}" for x in m["flight_s"]) or "none"),
        (
            "peak vertical force FL FR HL HR (N)",
            lambda m: " ".join(f"{x:.0f}" for x in m["peak_vertical_force_n"].values()),
        ),
        ("peak total vertical force (body weights)", lambda m: _f(m["peak_total_vertical_force_body_weights"], ".2f")),
        ("vertical impulse / (m g T)", lambda m: _f(m["vertical_impulse_ratio"], ".4f")),
        ("positive work per stride (J)", lambda m: _f(m.get("work", {}).get("positive_j"), ".1f")),
        ("absolute work per stride (J)", lambda m: _f(m.get("work", {}).get("absolute_j"), ".1f")),
        ("hydraulic proxy: mean sum abs(u sdot) (W)", lambda m: _f(m.get("work", {}).get("mean_abs_power_w"), ".0f")),
        ("constant-pressure supply proxy (W)", lambda m: _f(m.get("work", {}).get("mean_supply_power_w"), ".0f")),
        ("cost of transport (positive work / m g L)", lambda m: _f(m.get("work", {}).get("cost_of_transport"), ".3f")),
    ]
    lines = ["| quantity | " + " | ".join(names) + " |", "| --- |" + " --- |" * len(names)]
    for label, fn in rows:
        lines.append(f"| {label} | " + " | ".join(fn(ms[n]) for n in names) + " |")
    lines.append("")
    lines.append("| normalised deviation | " + " | ".join(result["deviations"]) + " |")
    lines.append("| --- |" + " --- |" * len(result["deviations"]))
    devs = list(result["deviations"].values())
    for label, key in (
        ("CoM height, means removed", "com_height_shape"),
        ("CoM height, with the mean offset", "com_height_with_mean_offset"),
        ("pitch", "pitch"),
        ("forward speed", "forward_speed"),
        ("vertical force (mean of feet)", "vertical_force_mean"),
        ("stance mismatch (fraction of stride)", "stance_mismatch_fraction"),
    ):
        lines.append(f"| {label} | " + " | ".join(_f(d[key]) for d in devs) + " |")
    lines.append(
        "| CoM height mean offset (m) | " + " | ".join(_f(d["com_height_mean_offset_m"], "+.4f") for d in devs) + " |"
    )
    for key in ("period", "stride_length", "peak_total_vertical_force", "vertical_impulse", "positive_work"):
        lines.append(
            f"| relative {key.replace('_', ' ')} | "
            + " | ".join(_f(d["relative"].get(key), "+.3f") for d in devs)
            + " |"
        )
    return "\n".join(lines) + "\n"


def _stance_ms(s: dict) -> str:
    return "+".join(f"{1e3 * d:.0f}" for d in s["duration_s"]) or "0"
