"""Wording shared by the panels and pages: counts with the right plural ("1 sample", "2 samples"),
and where to move the arm in words a newcomer understands ("12 cm too far away — pull it toward
you"), as seen from the tab's camera."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Seen from the tool's start view (app.server.HOME_CAMERA, behind the robot): +x away, +y left.
START_VIEW_FORWARD = (1.0, 0.0, 0.0)
Vec = np.ndarray | Sequence[float]  # a 3-vector, m or a direction (world)
MIN_HINT_M = 0.005  # a move shorter than this along an axis is not worth a word


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and ``noun`` in the singular for exactly one, else the plural (default: noun + "s")."""
    return f"{n} {noun if n == 1 else (plural or noun + 's')}"


def view_axes(forward: Vec | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(away, right): horizontal unit vectors (world) pointing away from the viewer and to their
    right, for a camera looking along ``forward`` (None or straight down: the start view)."""
    f = np.array(START_VIEW_FORWARD if forward is None else forward, float)
    f[2] = 0.0
    n = float(np.linalg.norm(f))
    if not np.isfinite(n) or n < 1e-6:
        f, n = np.array(START_VIEW_FORWARD), 1.0
    away = f / n
    right = np.cross(away, (0.0, 0.0, 1.0))
    return away, right


def _cm(m: float) -> int:
    return max(1, round(abs(m) * 100.0))


def move_words(move: Vec, forward: Vec | None = None) -> str:
    """How to move a point by ``move`` (m, world), in words, biggest part first, to the centimetre:
    "12 cm too far away — pull it toward you; 3 cm too low — lift it". Empty if every part is
    under :data:`MIN_HINT_M`. ``forward``: the viewer's camera direction (see :func:`view_axes`)."""
    v = np.asarray(move, float)
    away, right = view_axes(forward)
    parts = (
        (float(v @ away), "too close — push it away from you", "too far away — pull it toward you"),
        (float(v @ right), "too far left — move it right", "too far right — move it left"),
        (float(v[2]), "too low — lift it", "too high — lower it"),
    )
    words = [(abs(d), f"{_cm(d)} cm {plus if d > 0 else minus}") for d, plus, minus in parts if abs(d) >= MIN_HINT_M]
    return "; ".join(w for _, w in sorted(words, reverse=True))


def way_words(direction: Vec, forward: Vec | None = None) -> str:
    """The main way of a direction (world) in words: "up", "down", "left", "right", "toward you",
    "away from you"."""
    v = np.asarray(direction, float)
    away, right = view_axes(forward)
    parts = ((float(v @ away), "away from you", "toward you"), (float(v @ right), "right", "left"))
    parts += ((float(v[2]), "up", "down"),)
    d, plus, minus = max(parts, key=lambda p: abs(p[0]))
    return plus if d > 0 else minus


def link_words(link: str, elbow: str, wrist: str, hand: str, links: Sequence[str]) -> str:
    """A link's name as a newcomer says it: "the elbow", "the wrist", "the hand", "the upper arm",
    "the forearm", "the shoulder". ``links``: the arm's links base first."""
    if link == elbow:
        return "the elbow"
    if link == wrist:
        return "the wrist"
    if link == hand or (links and link == links[-1]):
        return "the hand"
    if link in links and elbow in links and wrist in links:
        i, e, w = links.index(link), links.index(elbow), links.index(wrist)
        if i < e - 1:
            return "the shoulder"
        if i < e:
            return "the upper arm"
        if i < w:
            return "the forearm"
        return "the hand"
    return f"the arm ({link})"
