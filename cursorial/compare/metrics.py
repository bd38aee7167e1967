"""Metrics of one profile and deviations between two: one set of functions over any source."""

from __future__ import annotations

import numpy as np

from cursorial.compare.contacts import debounce, intervals
from cursorial.compare.profile import StrideProfile, short_names
from robots.errors import CursorialError

GRAVITY = 9.81

DEVIATION_DEFINITION = (
    "normalised deviation of a signal s over one stride = RMS over the phase grid of (s_other - s_ref) "
    "divided by the range (max - min) of s_ref over the stride; for ground forces the divisor is the "
    "largest |force component| of the reference over all feet and the stride. Scalars: relative "
    "difference (other - ref) / |ref|. CoM height: com_height_shape is the normalised deviation with each "
    "profile's mean removed (the template's point-mass height and the full body's CoM differ by a "
    "constant, which says nothing about the motion); com_height_mean_offset_m is that constant, "
    "mean(other) - mean(ref) in m; com_height_with_mean_offset is the normalised deviation of the heights "
    "as they are (its square = com_height_shape^2 + (offset / range)^2). Stance: a cell "
    "is stance when the foot is in contact for more than half of it; stance or flight runs shorter than "
    "3 cells are contact chatter and merged away."
)


def metrics(p: StrideProfile) -> dict:
    """Every scalar of the comparison for one profile (SI units)."""
    P = len(p.phase)
    dphi_s = p.period_s / P
    g = GRAVITY
    stance = np.column_stack([debounce(p.stance[:, i] > 0.5) for i in range(p.stance.shape[1])])
    fz_total = p.forces_n[:, :, 2].sum(axis=1)
    impulse = float(fz_total.sum() * dphi_s)
    feet = short_names(p.feet)
    stance_s = {}
    for i, n in enumerate(feet):
        runs = intervals(stance[:, i])
        stance_s[n] = {
            "duration_s": [round(c * dphi_s, 5) for _, c in runs],
            "touchdown_phase": [round(s / P, 4) for s, _ in runs],
            "duty_factor": round(float(stance[:, i].mean()), 4),
        }
    flights = intervals(debounce(~stance.any(axis=1)))
    out = {
        "source": p.source,
        "strides_averaged": p.strides_averaged,
        "period_s": p.period_s,
        "stride_frequency_hz": p.frequency_hz,
        "stride_length_m": p.stride_length_m,
        "mean_speed_m_s": p.speed_m_s,
        "mass_kg": p.mass_kg,
        "com_height_m": {"mean": float(p.com_z_m.mean()), "min": float(p.com_z_m.min()), "max": float(p.com_z_m.max())},
        "pitch_rad": {
            "mean": float(p.pitch_rad.mean()),
            "min": float(p.pitch_rad.min()),
            "max": float(p.pitch_rad.max()),
        },
        "forward_speed_m_s": {
            "mean": float(p.vx_m_s.mean()),
            "min": float(p.vx_m_s.min()),
            "max": float(p.vx_m_s.max()),
        },
        "stance": stance_s,
        "flight_s": [round(c * dphi_s, 5) for _, c in flights],
        "peak_vertical_force_n": {n: float(p.forces_n[:, i, 2].max()) for i, n in enumerate(feet)},
        "peak_force_norm_n": {n: float(np.linalg.norm(p.forces_n[:, i], axis=1).max()) for i, n in enumerate(feet)},
        "peak_total_vertical_force_n": float(fz_total.max()),
        "peak_total_vertical_force_body_weights": float(fz_total.max() / (p.mass_kg * g)),
        "vertical_impulse_n_s": impulse,
        "weight_impulse_n_s": p.mass_kg * g * p.period_s,
        "vertical_impulse_ratio": impulse / (p.mass_kg * g * p.period_s),
    }
    if p.power_w is not None:
        pos = float(p.positive_power_w.sum() * dphi_s)
        out["work"] = {
            "net_j": float(p.power_w.sum() * dphi_s),
            "positive_j": pos,
            "absolute_j": float(p.abs_power_w.sum() * dphi_s),
            "mean_abs_power_w": float(p.abs_power_w.mean()),
            "peak_abs_power_w": float(p.abs_power_w.max()),
            "cost_of_transport": pos / (p.mass_kg * g * p.stride_length_m),
        }
        if p.supply_power_w is not None:
            out["work"]["mean_supply_power_w"] = float(p.supply_power_w.mean())
    out["notes"] = p.notes
    return out


def _nrmse(ref: np.ndarray, other: np.ndarray, scale: float) -> float | None:
    if not scale > 1e-12:
        return None
    return float(np.sqrt(np.mean((np.asarray(other) - np.asarray(ref)) ** 2)) / scale)


def _rel(a: float | None, b: float | None) -> float | None:
    if a is None or b is None or abs(a) < 1e-12:
        return None
    return float((b - a) / abs(a))


def deviation(ref: StrideProfile, other: StrideProfile) -> dict:
    """Normalised deviations of ``other`` from ``ref`` (see :data:`DEVIATION_DEFINITION`)."""
    if len(ref.phase) != len(other.phase):
        raise CursorialError("profiles on different phase grids")
    fscale = float(np.abs(ref.forces_n).max())
    feet = short_names(ref.feet)
    out = {
        "reference": ref.source,
        "other": other.source,
        "com_height_shape": _nrmse(
            ref.com_z_m - ref.com_z_m.mean(), other.com_z_m - other.com_z_m.mean(), float(np.ptp(ref.com_z_m))
        ),
        "com_height_mean_offset_m": float(other.com_z_m.mean() - ref.com_z_m.mean()),
        "com_height_with_mean_offset": _nrmse(ref.com_z_m, other.com_z_m, float(np.ptp(ref.com_z_m))),
        "pitch": _nrmse(ref.pitch_rad, other.pitch_rad, float(np.ptp(ref.pitch_rad))),
        "forward_speed": _nrmse(ref.vx_m_s, other.vx_m_s, float(np.ptp(ref.vx_m_s))),
        "vertical_force": {
            n: _nrmse(ref.forces_n[:, i, 2], other.forces_n[:, i, 2], fscale) for i, n in enumerate(feet)
        },
        "forward_force": {
            n: _nrmse(ref.forces_n[:, i, 0], other.forces_n[:, i, 0], fscale) for i, n in enumerate(feet)
        },
        "stance_mismatch_fraction": float(np.mean((ref.stance > 0.5) != (other.stance > 0.5))),
    }
    out["vertical_force_mean"] = float(np.mean([v for v in out["vertical_force"].values() if v is not None]))
    ma, mb = metrics(ref), metrics(other)
    out["relative"] = {
        "period": _rel(ma["period_s"], mb["period_s"]),
        "stride_length": _rel(ma["stride_length_m"], mb["stride_length_m"]),
        "peak_total_vertical_force": _rel(ma["peak_total_vertical_force_n"], mb["peak_total_vertical_force_n"]),
        "vertical_impulse": _rel(ma["vertical_impulse_n_s"], mb["vertical_impulse_n_s"]),
        "mean_com_height": _rel(ma["com_height_m"]["mean"], mb["com_height_m"]["mean"]),
    }
    if "work" in ma and "work" in mb:
        out["relative"]["positive_work"] = _rel(ma["work"]["positive_j"], mb["work"]["positive_j"])
    return out


def comparison(profiles: list[StrideProfile]) -> dict:
    """Metrics per profile and deviations between neighbours in the list (template -> OCP -> closed loop)."""
    return {
        "definition": DEVIATION_DEFINITION,
        "phase": "phase 0 = touch-down of the reference foot "
        + (short_names(profiles[0].feet)[0] if profiles else "")
        + f"; {len(profiles[0].phase) if profiles else 0} cells per stride",
        "metrics": {p.source: metrics(p) for p in profiles},
        "deviations": {
            f"{a.source} vs {b.source}": deviation(a, b) for a, b in zip(profiles[:-1], profiles[1:], strict=True)
        },
    }
