"""What helps a newcomer teach: where to move in words (to the centimetre, facing the camera), the
way into a box, the guided pull of *Bring the hand*, what touches what and the way out, a held
handle that switches to gravity compensation whatever its force, and one clock per session."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.wording import link_words, move_words, view_axes, way_words
from flexirob_core.cell.guided_pull import GuidedPull
from flexirob_core.cell.posture import posture_check
from flexirob_core.cell.scene import Area, load_scene, scene_path
from flexirob_core.errors import BackendError, GuidedPullError
from flexirob_core.robot.backend import check_start_time
from flexirob_core.robot.collision import CollisionMonitor
from flexirob_core.robot.model import RobotModel
from flexirob_core.teaching.interaction_controller import InteractionController, InteractionThresholds, Mode

# ---- words ------------------------------------------------------------------------------------


def test_move_words_from_the_start_view_name_each_axis_to_the_centimetre():
    # Start view: behind the robot looking along +x, so +x is away from the viewer, +y left.
    assert move_words((-0.12, 0.0, 0.0)) == "12 cm too far away — pull it toward you"
    assert move_words((0.034, 0.0, 0.0)) == "3 cm too close — push it away from you"
    assert move_words((0.0, 0.05, 0.0)) == "5 cm too far right — move it left"
    assert move_words((0.0, -0.05, 0.0)) == "5 cm too far left — move it right"
    assert move_words((0.0, 0.0, 0.011)) == "1 cm too low — lift it"
    assert move_words((0.0, 0.0, -0.2)) == "20 cm too high — lower it"
    # Biggest first; parts under 5 mm are left out; a tiny move has no words.
    assert move_words((0.02, -0.004, -0.07)) == "7 cm too high — lower it; 2 cm too close — push it away from you"
    assert move_words((0.004, 0.0, -0.003)) == ""
    # Down to 1 cm: 6 mm is "1 cm", never "0 cm".
    assert move_words((0.006, 0.0, 0.0)).startswith("1 cm")


def test_move_words_turn_with_the_camera():
    # A camera on the robot's left looking toward −y: "away" is −y, "right" is −x.
    forward = (0.0, -1.0, -0.5)
    away, right = view_axes(forward)
    assert np.allclose(away, (0, -1, 0)) and np.allclose(right, (-1, 0, 0))
    assert move_words((0.0, -0.10, 0.0), forward) == "10 cm too close — push it away from you"
    assert move_words((0.08, 0.0, 0.0), forward) == "8 cm too far right — move it left"
    # A camera looking straight down falls back to the start view.
    assert np.allclose(view_axes((0, 0, -1))[0], (1, 0, 0))
    assert way_words((0.0, 0.0, 1.0)) == "up" and way_words((0.0, 1.0, 0.2)) == "left"
    assert way_words((-1.0, 0.1, 0.0)) == "toward you"


def test_link_words_name_the_lwr_links_as_a_newcomer_would():
    r = RobotModel.lwr()
    words = {
        link: link_words(link, r.spec.elbow_frame, r.spec.wrist_frame, r.spec.ee_frame, r.link_names)
        for link in r.link_names
    }
    assert words[r.spec.elbow_frame] == "the elbow"
    assert words[r.spec.wrist_frame] == "the wrist"
    assert words[r.spec.ee_frame] == "the hand"
    assert words["lwr_link_3"] == "the upper arm" and words["lwr_link_5"] == "the forearm"
    assert link_words("other", "e", "w", "h", ()) == "the arm (other)"


# ---- the way into a box ---------------------------------------------------------------------------


def test_offset_to_is_the_shortest_move_into_the_box():
    a = Area("left", np.array([0.0, 0.0, 0.0]), np.array([1.0, 2.0, 3.0]))
    assert np.allclose(a.offset_to([0.5, 1.0, 1.0]), 0.0)  # inside
    assert np.allclose(a.offset_to([-0.2, 1.0, 4.0]), [0.2, 0.0, -1.0])
    x = np.array([1.5, -0.5, 1.0])
    assert a.contains(x + a.offset_to(x))
    # Any other point of the box is at least as far (hand computation on a grid of the box).
    grid = np.stack(np.meshgrid(*[np.linspace(lo, hi, 11) for lo, hi in zip(a.min, a.max, strict=True)]), -1)
    assert np.linalg.norm(a.offset_to(x)) <= np.min(np.linalg.norm(grid.reshape(-1, 3) - x, axis=1)) + 1e-12


def test_posture_check_says_the_way_into_the_nearest_box():
    r = RobotModel.lwr()
    scene = load_scene(scene_path("A"))
    q = r.home.copy()
    check = posture_check(r, scene, q)
    x = r.fk_ee(q)
    area = scene.training_areas[check.area]
    assert np.allclose(check.to_box, area.offset_to(x)) and math.isclose(check.distance, np.linalg.norm(check.to_box))
    assert np.allclose(np.asarray(check.to_centre) + x, area.center)


# ---- the guided pull --------------------------------------------------------------------------------


def test_guided_pull_moves_smoothly_from_start_to_goal():
    g = GuidedPull(np.zeros(3), np.array([0.3, 0.0, 0.0]), t0=10.0, speed=0.2)
    assert math.isclose(g.duration, 1.5 * 0.3 / 0.2)
    assert np.allclose(g.target(9.0), 0.0) and np.allclose(g.target(10.0), 0.0)
    assert np.allclose(g.target(10.0 + g.duration / 2), [0.15, 0, 0])  # smooth step: half way at half time
    assert np.allclose(g.target(100.0), [0.3, 0, 0])
    ts = np.linspace(10.0, 10.0 + g.duration, 200)
    xs = np.array([g.target(t)[0] for t in ts])
    v = np.diff(xs) / np.diff(ts)
    assert np.all(v >= -1e-12) and v.max() <= 0.2 + 1e-6  # never back, peak speed = speed
    assert v[0] < 0.01 and v[-1] < 0.01  # zero speed at both ends: the arm does not coast on
    assert not g.arrived(10.1, g.goal, True)  # the target is not there yet
    assert not g.arrived(20.0, g.goal + [0.02, 0, 0], True)  # 2 cm off
    assert not g.arrived(20.0, g.goal, False)  # still moving
    assert g.arrived(20.0, g.goal + [0.005, 0, 0], True)
    assert g.timed_out(10.0 + g.timeout) and not g.timed_out(10.0 + g.timeout - 0.1)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"start": [np.nan, 0, 0]},
        {"goal": [0, np.inf, 0]},
        {"speed": 0.0},
        {"speed": 5.0},
        {"timeout": 0.0},
        {"t0": float("nan")},
    ],
)
def test_guided_pull_refuses_bad_values(kwargs):
    args = {"start": np.zeros(3), "goal": np.ones(3), "t0": 0.0, **kwargs}
    with pytest.raises(GuidedPullError):
        GuidedPull(**args)


# ---- what touches what --------------------------------------------------------------------------------


class _Sphere:
    def __init__(self, name: str, position, radius: float) -> None:
        self.name, self.shape, self.position, self.size = name, "sphere", np.asarray(position, float), (radius,)

    def rotation(self) -> np.ndarray:
        return np.eye(3)


def test_touches_report_contact_and_near_misses_with_the_way_out():
    r = RobotModel.lwr()
    q = r.home.copy()
    elbow = r.elbow_position(q)
    # A ball beside the elbow (+y of it), first clear by 2 cm of the nearest link, then pressed in.
    far = CollisionMonitor(r, [_Sphere("ball", elbow + [0.0, 0.30, 0.0], 0.05)])
    d_free = far.check(q).min_distance
    assert far.touches(q, margin=d_free - 1e-3) == ()
    near = far.touches(q, margin=d_free + 1e-3)
    assert near and math.isclose(near[0].distance, d_free, abs_tol=1e-6)
    assert near[0].away[1] < -0.9  # the ball is on the +y side: the way out is −y
    pressed = CollisionMonitor(r, [_Sphere("ball", elbow + [0.0, 0.07, 0.0], 0.05)])
    hit = pressed.touches(q, margin=0.005)
    assert hit and hit[0].distance == 0.0 and hit[0].obstacle == "ball"
    assert {t.link for t in hit} >= set(pressed.check(q).links)  # every colliding link is reported
    assert np.isclose(np.linalg.norm(hit[0].away), 1.0) and hit[0].away[1] < 0.0


# ---- a held handle switches, whatever its force ---------------------------------------------------------


@pytest.mark.parametrize("hold_switches", [False, True])
def test_a_held_handle_switches_to_gravity_compensation_only_where_holding_is_known(hold_switches):
    r = RobotModel.lwr()
    ic = InteractionController(r, InteractionThresholds(hold_switches=hold_switches))
    q, dq = r.home.copy(), np.zeros(7)
    small = np.array([0.0, 0.0, 3.0])  # 3 N: a 1 cm browser drag on a 300 N/m spring, under f_on = 8 N
    for k in range(200):
        ic.update(k * 1e-3, q, dq, small, held=True)
    assert ic.mode is (Mode.GRAVITY_COMPENSATION if hold_switches else Mode.HOLDING)
    if hold_switches:
        assert "a person holds the arm" in ic.events[-1].reason
    # Not held: the same small force never switches (f_on is for force sensing alone).
    ic2 = InteractionController(r, InteractionThresholds(hold_switches=hold_switches))
    for k in range(200):
        ic2.update(k * 1e-3, q, dq, small, held=False)
    assert ic2.mode is Mode.HOLDING


# ---- one clock -----------------------------------------------------------------------------------------


def test_a_backend_clock_can_start_late_within_its_bound():
    from flexirob_core.robot.kinematic_backend import KinematicBackend

    b = KinematicBackend(RobotModel.lwr(), t0=12.5)
    assert b.t == 12.5 and b.state().t == 12.5
    b.step(np.zeros(7))
    assert math.isclose(b.t, 12.501)
    for bad in (-1.0, float("nan"), float("inf"), 1e9):
        with pytest.raises(BackendError, match="t0 must be"):
            check_start_time(bad)
