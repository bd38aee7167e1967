"""Overlay plots of the profiles: stride signals, ground forces per foot, stance bars."""

from __future__ import annotations

from pathlib import Path

from cursorial.compare.contacts import intervals
from cursorial.compare.profile import StrideProfile, short_names

COLOURS = {"template": "tab:blue", "ocp": "tab:orange", "closed loop": "tab:green"}


def plot(profiles: list[StrideProfile], out_dir: Path, title: str) -> dict[str, Path]:
    """Overlay plots: ``stride.png`` (CoM height, pitch, forward speed, power), ``forces.png`` (per-foot
    vertical and forward ground force) and ``footfalls.png`` (stance bars per foot and source)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    paths = {}
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for p in profiles:
        c = COLOURS.get(p.source)
        lab = f"{p.source} (T {p.period_s * 1e3:.0f} ms)"
        axes[0].plot(p.phase, p.com_z_m, color=c, label=lab)
        axes[1].plot(p.phase, p.pitch_rad, color=c)
        axes[2].plot(p.phase, p.vx_m_s, color=c)
        if p.abs_power_w is not None:
            axes[3].plot(p.phase, p.power_w / 1e3, color=c)
    axes[0].set_ylabel("CoM height (m)")
    axes[1].set_ylabel("pitch (rad, + nose down)")
    axes[2].set_ylabel("CoM forward speed (m/s)")
    axes[3].set_ylabel("net power (kW)")
    axes[3].set_xlabel("stride phase (0 = FL touch-down)")
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    paths["stride"] = out_dir / "stride.png"
    fig.savefig(paths["stride"], dpi=90)
    plt.close(fig)

    feet = short_names(profiles[0].feet)
    fig, axes = plt.subplots(2, len(feet), figsize=(12, 5.5), sharex=True, sharey="row")
    for p in profiles:
        for i, n in enumerate(feet):
            axes[0, i].plot(p.phase, p.forces_n[:, i, 2], color=COLOURS.get(p.source), label=p.source)
            axes[1, i].plot(p.phase, p.forces_n[:, i, 0], color=COLOURS.get(p.source))
            axes[0, i].set_title(n)
    axes[0, 0].set_ylabel("vertical force (N)")
    axes[1, 0].set_ylabel("forward force (N)")
    axes[0, 0].legend(fontsize=8)
    for a in axes.flat:
        a.grid(alpha=0.3)
    for a in axes[1]:
        a.set_xlabel("stride phase")
    fig.suptitle(f"{title}: ground reaction forces")
    fig.tight_layout()
    paths["forces"] = out_dir / "forces.png"
    fig.savefig(paths["forces"], dpi=90)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 0.6 + 0.45 * len(feet) * len(profiles)))
    labels = []
    row = 0
    for i, n in enumerate(feet):
        for p in profiles:
            P = len(p.phase)
            for s, c in intervals(p.stance[:, i] > 0.5):
                spans = [(s / P, c / P)] if s + c <= P else [(s / P, (P - s) / P), (0.0, (s + c - P) / P)]
                ax.broken_barh(spans, (row - 0.4, 0.8), color=COLOURS.get(p.source))
            labels.append(f"{n} {p.source}")
            row += 1
    ax.set_yticks(range(row))
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_xlim(0, 1)
    ax.invert_yaxis()
    ax.set_xlabel("stride phase")
    ax.set_title(f"{title}: stance per foot")
    fig.tight_layout()
    paths["footfalls"] = out_dir / "footfalls.png"
    fig.savefig(paths["footfalls"], dpi=90)
    plt.close(fig)
    return paths
