"""Contact events: touch-downs and strides in time samples, stance runs on the circular phase grid."""

from __future__ import annotations

import numpy as np

from robots.errors import CursorialError

#: closed loop: ignore touch-downs before this time (s), then average the last ``STRIDES`` strides
#: (20: the demo's 8 s give 24 after the settling; over 5 its closed-loop impulse ratio differed by
#: 1.6 % between two runs of one build, over all its strides by 0.3 %)
SETTLE_S = 1.0
STRIDES = 20


def first_touchdown(t: np.ndarray, contact: np.ndarray, period_s: float) -> float:
    """Time of the first rising edge of a periodic contact signal (sample k in [t_k, t_k+1))."""
    c = np.asarray(contact, dtype=bool)
    rise = np.flatnonzero(c & ~np.roll(c, 1))
    if rise.size == 0:
        raise CursorialError("the reference foot never touches down in this stride")
    return float(t[rise[0]]) % period_s


def touchdowns(t: np.ndarray, contact: np.ndarray, min_flight_s: float = 0.03) -> np.ndarray:
    """Touch-down times of one foot from a sampled contact flag: rising edges that follow at least
    ``min_flight_s`` without contact (debounces contact chatter at impact)."""
    c = np.asarray(contact, dtype=bool)
    out = []
    last_contact = -np.inf
    for k in range(1, len(c)):
        if c[k]:
            if not c[k - 1] and t[k] - last_contact >= min_flight_s:
                out.append(t[k])
            last_contact = t[k]
    return np.array(out)


def stride_windows(
    t: np.ndarray,
    contact: np.ndarray,
    settle_s: float = SETTLE_S,
    strides: int = STRIDES,
    end_s: float | None = None,
    min_stride_s: float = 0.0,
) -> list[tuple[float, float]]:
    """The last ``strides`` complete strides (successive touch-downs of the foot) after ``settle_s``
    and before ``end_s`` (default: the last sample). A touch-down less than ``min_stride_s`` after
    the previous one is a bounce within the same stance, not a new stride."""
    end = float(t[-1]) if end_s is None else end_s
    td: list[float] = []
    for x in touchdowns(t, contact):
        if settle_s <= x <= end and (not td or x - td[-1] >= min_stride_s):
            td.append(float(x))
    pairs = list(zip(td[:-1], td[1:], strict=False))
    return [(float(a), float(b)) for a, b in pairs[-strides:]]


def intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    """Circular runs of True in a boolean cell array as (first cell, cells) pairs."""
    m = np.asarray(mask, dtype=bool)
    n = len(m)
    if m.all():
        return [(0, n)]
    if not m.any():
        return []
    start = int(np.flatnonzero(~m)[0])  # rotate so the array starts in a False cell
    r = np.roll(m, -start)
    out, k = [], 0
    while k < n:
        if r[k]:
            j = k
            while j < n and r[j]:
                j += 1
            out.append(((k + start) % n, j - k))
            k = j
        else:
            k += 1
    return out


#: stance and flight runs shorter than this many phase cells are contact chatter, not phases
MIN_PHASE_CELLS = 3


def debounce(mask: np.ndarray, cells: int = MIN_PHASE_CELLS) -> np.ndarray:
    """Circular boolean cells with gaps shorter than ``cells`` filled, then runs shorter than
    ``cells`` removed (a foot bouncing at touch-down stays one stance)."""
    m = np.asarray(mask, dtype=bool).copy()
    n = len(m)
    for s, c in intervals(~m):
        if c < cells and c < n:
            m[np.arange(s, s + c) % n] = True
    for s, c in intervals(m):
        if c < cells:
            m[np.arange(s, s + c) % n] = False
    return m
