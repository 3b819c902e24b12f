"""Every transition of the interaction state machine, its hysteresis, and noise that must not
flip a mode. Driven with synthetic force/motion signals (no physics) at 1 kHz."""

from __future__ import annotations

import numpy as np
import pytest

from flexirob_core.robot.control_modes import GravityCompensation, Holding, ImpedanceMode
from flexirob_core.teaching.interaction_controller import (
    CommandRefused,
    InteractionController,
    InteractionThresholds,
    Mode,
)

DT = 1e-3


class Driver:
    """Feeds the controller (force magnitude, joint speed) for a duration; records callbacks."""

    def __init__(self, robot, **kw):
        self.robot = robot
        self.t = 0.0
        self.q = robot.home.copy()
        self.starts, self.samples, self.ends = [], [], []
        self.ic = InteractionController(
            robot,
            InteractionThresholds(**kw),
            on_area_start=lambda q, x, t: self.starts.append((q, x, t)),
            on_sample=lambda t, q, dq, f: self.samples.append(t),
            on_area_end=lambda t, keep: self.ends.append(keep),
        )

    def run(self, seconds, force=0.0, speed=0.0, noise=0.0, rng=None, held=False):
        mode = None
        for _ in range(int(round(seconds / DT))):
            f = force + (rng.normal(0, noise) if noise else 0.0)
            dq = np.zeros(7)
            dq[0] = speed
            mode = self.ic.update(self.t, self.q, dq, np.array([abs(f), 0.0, 0.0]), held=held)
            self.t += DT
        return mode


@pytest.fixture
def drv(lwr):
    return Driver(lwr)


def test_starts_holding_the_current_posture(drv):
    mode = drv.run(0.1)
    assert drv.ic.mode is Mode.HOLDING
    assert isinstance(mode, Holding)
    assert np.allclose(mode.q_cmd, drv.q)


def test_force_above_threshold_for_the_window_enters_gravity_compensation(drv):
    drv.run(0.03, force=12.0)  # shorter than time_on = 0.05 s
    assert drv.ic.mode is Mode.HOLDING
    drv.run(0.1)
    drv.run(0.06, force=12.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    event = drv.ic.events[-1]
    assert (event.from_mode, event.to_mode) == ("holding", "gravity_compensation")
    assert "force" in event.reason and event.t == pytest.approx(drv.t - 0.011, abs=0.01)


def test_stillness_enters_impedance_at_q_init(drv):
    drv.run(0.06, force=12.0)
    drv.run(0.5, force=0.0, speed=0.3)  # still moving: stays in gravity compensation
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    mode = drv.run(0.9, force=0.0, speed=0.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION  # not still long enough yet
    assert isinstance(mode, GravityCompensation)
    mode = drv.run(0.2)
    assert drv.ic.mode is Mode.IMPEDANCE
    assert isinstance(mode, ImpedanceMode)
    assert np.allclose(mode.q0, drv.q)
    assert len(drv.starts) == 1 and np.allclose(drv.starts[0][1], drv.robot.fk_ee(drv.q))
    drv.run(0.1, force=5.0)
    assert len(drv.samples) >= 100  # every step is offered to the recorder


def test_a_moderate_force_while_still_does_not_start_impedance(drv):
    """Hysteresis: the person still leaning on the arm (force > f_off) keeps gravity compensation."""
    drv.run(0.06, force=12.0)
    drv.run(3.0, force=5.0, speed=0.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION


def enter_impedance(drv):
    drv.run(0.06, force=12.0)
    drv.run(1.1)
    assert drv.ic.mode is Mode.IMPEDANCE


def test_strong_push_finishes_the_area_into_gravity_compensation(drv):
    enter_impedance(drv)
    drv.run(0.3, force=50.0)  # shorter than time_strong = 0.4 s
    assert drv.ic.mode is Mode.IMPEDANCE
    drv.run(0.45, force=50.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    assert drv.ends == [True]
    kinds = [e.kind for e in drv.ic.events]
    assert "area_finished" in kinds


def test_finish_and_discard_commands(drv):
    enter_impedance(drv)
    drv.ic.finish_area()
    assert drv.ic.mode is Mode.HOLDING and drv.ends == [True]
    enter_impedance(drv)
    drv.ic.discard_area()
    assert drv.ic.mode is Mode.HOLDING and drv.ends == [True, False]
    with pytest.raises(CommandRefused, match="no area is being recorded"):
        drv.ic.finish_area()
    with pytest.raises(CommandRefused):
        drv.ic.discard_area()


def test_training_and_execution_transitions(drv):
    drv.ic.start_training()
    assert drv.ic.mode is Mode.TRAINING
    with pytest.raises(CommandRefused, match="wait until training has finished before executing"):
        drv.ic.execute()
    drv.ic.training_done()
    assert drv.ic.mode is Mode.HOLDING
    drv.ic.execute()
    assert drv.ic.mode is Mode.EXECUTING
    drv.ic.execution_done()
    assert drv.ic.mode is Mode.HOLDING


def test_a_grab_during_training_gives_gravity_compensation_and_training_goes_on(drv):
    drv.ic.start_training()
    drv.run(0.06, force=12.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    drv.ic.training_done()  # the background job ended: logged, the mode stays
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    assert drv.ic.events[-1].kind == "training_finished"


def test_a_grab_stops_execution(drv):
    drv.ic.execute()
    drv.run(0.06, force=12.0)
    assert drv.ic.mode is Mode.HOLDING
    assert "during execution" in drv.ic.events[-1].reason


def test_cannot_train_while_recording_and_abort_discards(drv):
    enter_impedance(drv)
    with pytest.raises(CommandRefused, match="finish or discard the area you are recording before training"):
        drv.ic.start_training()
    drv.ic.abort()
    assert drv.ic.mode is Mode.HOLDING and drv.ends == [False]


def test_sensor_noise_does_not_flip_modes(drv):
    """Noise of 2 N rms around 0 (peaks above f_on for a few ms) must not leave holding, and
    noise around a steady 20 N hold must not drop gravity compensation into impedance."""
    rng = np.random.default_rng(0)
    drv.run(5.0, force=0.0, noise=2.0, rng=rng)
    assert drv.ic.mode is Mode.HOLDING
    drv.run(0.1, force=20.0)
    drv.run(5.0, force=20.0, noise=6.0, rng=rng)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    assert [e.to_mode for e in drv.ic.events] == ["gravity_compensation"]


def test_noise_in_impedance_does_not_finish_the_area(drv):
    enter_impedance(drv)
    rng = np.random.default_rng(1)
    drv.run(5.0, force=25.0, noise=8.0, rng=rng)  # a person wiggling the hand firmly
    assert drv.ic.mode is Mode.IMPEDANCE


def test_thresholds_are_validated():
    with pytest.raises(ValueError, match="hysteresis"):
        InteractionThresholds(force_on=3.0, force_off=5.0)
    with pytest.raises(ValueError):
        InteractionThresholds(still_time=0.0)


# --- the recording gate: only after letting go, never during training or while blocked ---------
def test_holding_a_handle_still_never_starts_recording(drv):
    drv.run(0.06, force=12.0, held=True)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    drv.run(3.0, force=0.0, speed=0.0, held=True)  # the mouse button down, the arm still, no force
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION and drv.starts == []
    assert "let go" in drv.ic.not_recording_reason
    drv.run(1.1, held=False)  # let go: recording starts after the still time
    assert drv.ic.mode is Mode.IMPEDANCE and len(drv.starts) == 1
    assert drv.ic.not_recording_reason is None


def test_a_still_arm_during_training_does_not_record_and_goes_back_to_training(drv):
    drv.ic.start_training()
    drv.run(0.06, force=12.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    assert "training is running" in drv.ic.not_recording_reason
    drv.run(2.0)  # let go and still
    assert drv.ic.mode is Mode.TRAINING and drv.starts == []
    assert "not recording: training is running" in drv.ic.events[-1].reason
    drv.run(0.06, force=12.0)  # still movable
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    drv.ic.training_done()
    drv.run(1.1)  # training over: a still arm records again
    assert drv.ic.mode is Mode.IMPEDANCE and len(drv.starts) == 1


def test_a_blocked_recording_leaves_the_arm_movable_and_says_why(drv):
    drv.ic.block_recording("tab", "another tab is moving the robot")
    drv.run(0.06, force=12.0)
    assert drv.ic.mode is Mode.GRAVITY_COMPENSATION
    assert drv.ic.not_recording_reason == "another tab is moving the robot"
    drv.run(0.06, force=12.0, held=True)  # held: letting go would not record either, and it says why
    assert drv.ic.not_recording_reason == "you are holding the arm, and another tab is moving the robot"
    drv.run(2.0)
    assert drv.ic.mode is Mode.HOLDING and drv.starts == []
    drv.ic.execute()  # holding: execution is possible, no area blocks it
    drv.ic.execution_done()
    drv.ic.unblock_recording("tab")
    drv.run(0.06, force=12.0)
    drv.run(1.1)
    assert drv.ic.mode is Mode.IMPEDANCE


def test_refusals_are_in_the_users_words(drv):
    enter_impedance(drv)
    with pytest.raises(CommandRefused, match="^finish or discard the area you are recording before executing$"):
        drv.ic.execute()
    drv.ic.finish_area()
    with pytest.raises(CommandRefused, match="nothing to finish"):
        drv.ic.finish_area()
    for e in drv.ic.events:  # mode names stay in the log, not in what the user is told
        assert e.reason
