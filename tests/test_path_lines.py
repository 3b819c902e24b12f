"""The 3D view's path lines (app/path_lines.py): an executed path is red only where the arm was
in contact, and the preview's approach from the hand is dashed and judged on its own."""

from __future__ import annotations

import numpy as np

from app.path_lines import (
    APPROACH_CLEAR,
    CLEAR,
    CONTACT,
    DASH_M,
    PREVIEW_CLEAR,
    colliding_ranges,
    executed_lines,
    preview_lines,
    red_segments,
)


def _is(colors: np.ndarray, rgb) -> np.ndarray:
    """Per segment: both ends have colour ``rgb``."""
    return np.all(colors == np.asarray(rgb, np.uint8), axis=(1, 2))


def test_two_short_contacts_give_two_short_red_stretches_not_a_red_path():
    """The issue's case: the pad showed two short red stretches, 3D turned the whole path red."""
    flags = np.zeros(40, bool)
    flags[10:13] = True  # cycles 10, 11, 12 in contact
    flags[30] = True  # one cycle
    pts = np.column_stack([np.linspace(0, 0.39, 40), np.zeros(40), np.full(40, 0.3)])
    segs, colors = executed_lines(pts, flags)
    assert segs.shape == (39, 2, 3) and colors.shape == (39, 2, 3) and colors.dtype == np.uint8
    red = _is(colors, CONTACT)
    # Written out by hand: segment i joins points i and i + 1; red if either end touched.
    want = np.zeros(39, bool)
    want[[9, 10, 11, 12, 29, 30]] = True
    assert np.array_equal(red, want)
    assert np.array_equal(_is(colors, CLEAR), ~want)
    assert np.array_equal(segs[:, 0], pts[:-1]) and np.array_equal(segs[:, 1], pts[1:])
    assert colliding_ranges(flags) == [(10, 13), (30, 31)]


def test_no_contact_is_all_green_and_constant_contact_all_red():
    pts = np.random.default_rng(0).normal(size=(6, 3))
    _, colors = executed_lines(pts, np.zeros(6, bool))
    assert _is(colors, CLEAR).all()
    _, colors = executed_lines(pts, np.ones(6, bool))
    assert _is(colors, CONTACT).all()
    assert colliding_ranges(np.ones(6, bool)) == [(0, 6)] and colliding_ranges([]) == []
    assert red_segments([True]).shape == (0,)


def test_a_running_path_with_fewer_flags_than_points_is_green_past_them():
    pts = np.zeros((5, 3))
    _, colors = executed_lines(pts, [False, True])
    assert list(_is(colors, CONTACT)) == [True, True, False, False]


def test_the_preview_approach_is_dashed_and_coloured_apart_from_the_stroke():
    hand, start = np.array([0.5, 0.3, 0.4]), np.array([0.5, -0.1, 0.4])  # a 0.40 m approach
    stroke = np.array([start, start + [0, 0, 0.1], start + [0, -0.1, 0.1]])
    pts = np.vstack([hand, stroke])
    segs, colors = preview_lines(pts, [False, False, True], [False, False, False], approach=1)
    n_dash = int(0.40 / (2 * DASH_M))
    assert len(segs) == n_dash + 2  # the approach in dashes, then the stroke's two segments whole
    dashes, rest = segs[:n_dash], segs[n_dash:]
    # The dashes lie on the approach, half of it drawn, with gaps between them.
    d = start - hand
    u = np.einsum("kij,j->ki", dashes - hand, d) / (d @ d)
    assert np.allclose(dashes - hand, u[..., None] * d) and u.min() >= 0 and u.max() <= 1
    assert np.isclose(np.linalg.norm(dashes[:, 1] - dashes[:, 0], axis=1).sum(), 0.20)
    assert np.all(u[1:, 0] > u[:-1, 1])  # a gap before each next dash
    assert _is(colors[:n_dash], APPROACH_CLEAR).all()
    assert np.array_equal(rest, np.stack([stroke[:-1], stroke[1:]], axis=1))
    assert _is(colors[n_dash:], PREVIEW_CLEAR)[0] and _is(colors[n_dash:], CONTACT)[1]
    # A colliding approach is red, still dashed.
    segs2, colors2 = preview_lines(pts, [True, False, False], [False, False, False], approach=1)
    assert len(segs2) == n_dash + 2 and _is(colors2[:n_dash], CONTACT).all()
    assert _is(colors2[n_dash:], PREVIEW_CLEAR).all()
    # Without an approach every segment is whole.
    segs3, _ = preview_lines(pts, [False] * 3, [False] * 3, approach=0)
    assert len(segs3) == 3
