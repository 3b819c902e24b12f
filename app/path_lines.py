"""The lines the 3D view draws for paths: the executed path red only where the arm was in
contact, and the pad's preview per segment with the approach from the hand dashed.

Pure numpy (no viser): :mod:`app.scene_view` and :mod:`app.server` hand the arrays to
``add_line_segments``. Points in m; colours RGB 0–255, one per segment end ((m, 2, 3) uint8).

Executed path: one point per 12 ms control cycle and one contact flag per point; the segment
between points i and i + 1 is red if the arm was in contact at either end (a contact at one
cycle reddens the two segments that meet there, the stretch the arm passed while touching), so
two short contacts give two short red stretches, never a red path. The pad draws the same rule
(:func:`colliding_ranges`, ``static/tablet.js``).
"""

from __future__ import annotations

import numpy as np

CLEAR = (39, 174, 96)  # executed without contact (green)
CONTACT = (230, 40, 40)  # in contact (red)
PREVIEW_CLEAR = (30, 132, 73)  # a previewed stroke segment without contact
PREVIEW_UNREACHABLE = (127, 140, 141)  # out of reach or followed inexactly (grey)
APPROACH_CLEAR = (93, 109, 126)  # the approach from the hand, no contact (slate, dashed)
DASH_M = 0.02  # m: dash and gap of the approach's dashes


def colliding_ranges(flags) -> list[tuple[int, int]]:
    """Runs of consecutive contact flags as half-open index ranges [i0, i1)."""
    f = np.asarray(flags, bool).reshape(-1)
    if not f.any():
        return []
    edges = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    return [(int(a), int(b)) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)]


def red_segments(flags) -> np.ndarray:
    """Per segment (n − 1,) of a path of n points with contact flags (n,): red if either end touched."""
    f = np.asarray(flags, bool).reshape(-1)
    if len(f) < 2:
        return np.zeros(0, dtype=bool)
    return f[:-1] | f[1:]


def _colors(rgb: np.ndarray) -> np.ndarray:
    """Per-segment colours (m, 3) → per-end colours (m, 2, 3) uint8."""
    return np.repeat(np.asarray(rgb, np.uint8).reshape(-1, 1, 3), 2, axis=1)


def executed_lines(points: np.ndarray, flags) -> tuple[np.ndarray, np.ndarray]:
    """Segments (n − 1, 2, 3) m of the executed path and their colours (red where in contact).

    ``flags`` may be shorter than ``points`` (a path still running): missing flags are no contact."""
    pts = np.asarray(points, float).reshape(-1, 3)
    f = np.zeros(len(pts), dtype=bool)
    given = np.asarray(flags, bool).reshape(-1)[: len(pts)]
    f[: len(given)] = given
    segs = np.stack([pts[:-1], pts[1:]], axis=1) if len(pts) >= 2 else np.zeros((0, 2, 3))
    red = red_segments(f)
    return segs, _colors(np.where(red[:, None], CONTACT, CLEAR))


def _dashes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The dashes (k, 2, 3) m of a dashed line from a to b (at least one)."""
    length = float(np.linalg.norm(b - a))
    n = max(1, int(length / (2 * DASH_M)))
    starts = np.arange(n) / n
    ends = starts + 0.5 / n
    return np.stack([a + np.outer(starts, b - a), a + np.outer(ends, b - a)], axis=1)


def preview_lines(points: np.ndarray, colliding, unreachable, approach: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Segments and colours of a previewed path: red contact, grey out of reach or inexact, green
    clear; the first ``approach`` segments (hand → stroke start) dashed, slate when clear."""
    pts = np.asarray(points, float).reshape(-1, 3)
    col = np.asarray(colliding, bool).reshape(-1)
    far = np.asarray(unreachable, bool).reshape(-1)
    segs, rgbs = [], []
    for i in range(len(pts) - 1):
        on_approach = i < approach
        rgb = CONTACT if col[i] else PREVIEW_UNREACHABLE if far[i] else APPROACH_CLEAR if on_approach else PREVIEW_CLEAR
        piece = _dashes(pts[i], pts[i + 1]) if on_approach else np.stack([pts[i], pts[i + 1]])[None]
        segs.append(piece)
        rgbs.append(np.tile(np.asarray(rgb, np.uint8), (len(piece), 1)))
    if not segs:
        return np.zeros((0, 2, 3)), np.zeros((0, 2, 3), np.uint8)
    return np.concatenate(segs), _colors(np.concatenate(rgbs))
