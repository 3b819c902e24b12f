"""The robot-backend seam: the work cell on a pybullet-free backend, τ_ext = Jᵀ F on both
simulated backends, and an interface that cannot be implemented half-way."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from flexirob_core.cell.workcell import WorkCell
from flexirob_core.errors import BackendError, CommandRefused
from flexirob_core.robot.backend import JointState, RobotBackend, SimulatedBackend
from flexirob_core.robot.kinematic_backend import KinematicBackend
from flexirob_core.study.arm import PhysicsArm
from flexirob_core.teaching.interaction_controller import Mode

Q = np.array([0.3, 0.6, -0.4, 1.2, 0.2, 0.9, -0.3])  # an arbitrary posture, no symmetry


def _pybullet(lwr):
    from flexirob_core.robot.pybullet_plant import PybulletPlant

    return PybulletPlant(lwr.spec, q0=Q)


def _kinematic(lwr):
    return KinematicBackend(lwr, q0=Q)


def test_work_cell_runs_without_pybullet():
    """In a fresh interpreter: build a cell on the kinematic backend, drag it, never load pybullet."""
    code = textwrap.dedent(
        """
        import sys
        import numpy as np
        from flexirob_core.cell.workcell import WorkCell
        from flexirob_core.robot.kinematic_backend import KinematicBackend
        from flexirob_core.robot.model import RobotModel

        robot = RobotModel.lwr()
        cell = WorkCell(robot=robot, backend=KinematicBackend(robot))
        cell.set_handle("hand", cell.handle_position("hand") + np.array([0.0, 0.1, 0.0]))
        cell.run(0.3)
        assert cell.mode.value == "gravity_compensation", cell.mode
        assert "pybullet" not in sys.modules, "pybullet was imported"
        print("ok", round(cell.t, 3))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ok", "0.3"]


def test_a_handle_drag_moves_the_arm_on_the_fake_backend(lwr):
    cell = WorkCell(robot=lwr, backend=KinematicBackend(lwr))
    assert cell.plant is cell.backend  # the old name still works
    x0 = cell.robot.fk_ee(cell.state.q)
    cell.set_handle("hand", cell.handle_position("hand") + np.array([0.0, 0.15, 0.0]))
    cell.run(0.1)
    assert cell.mode is Mode.GRAVITY_COMPENSATION  # the push switched the interaction controller
    cell.run(1.0)
    moved = cell.robot.fk_ee(cell.state.q) - x0
    assert moved[1] > 0.05  # followed the pull toward +y
    assert cell.t == pytest.approx(1.1)
    # the measured τ_ext is the handle's spring force through the hand Jacobian
    tau = cell.backend.external_torque()
    assert np.linalg.norm(tau) > 0.1
    cell.close()


def test_handles_need_a_simulated_backend(lwr):
    class ReadOnlyRobot(RobotBackend):
        """A stand-in for a real robot: the kinematic model without apply_external_force."""

        def __init__(self) -> None:
            self._sim = KinematicBackend(lwr)

        dt = property(lambda self: self._sim.dt)
        t = property(lambda self: self._sim.t)
        nq = property(lambda self: self._sim.nq)

        def state(self) -> JointState:
            return self._sim.state()

        def step(self, tau: np.ndarray) -> None:
            self._sim.step(tau)

        def reset(self, q: np.ndarray) -> None:
            self._sim.reset(q)

        def external_torque(self) -> np.ndarray:
            return self._sim.external_torque()

        def close(self) -> None:
            self._sim.close()

    cell = WorkCell(robot=lwr, backend=ReadOnlyRobot())
    assert not cell.simulated
    with pytest.raises(CommandRefused, match="pulls only a simulated robot"):
        cell.set_handle("hand", np.zeros(3))
    cell.run(0.05)  # holds still on a non-simulated backend
    assert cell.mode is Mode.HOLDING
    assert np.abs(cell.state.q - lwr.home).max() < 1e-6


def test_backend_with_q0_is_refused(lwr):
    with pytest.raises(BackendError, match="q0, realtime and t0 belong to the backend"):
        WorkCell(robot=lwr, backend=KinematicBackend(lwr), q0=lwr.home)


@pytest.mark.parametrize("make", [_kinematic, _pybullet], ids=["kinematic", "pybullet"])
def test_external_torque_is_jacobian_transpose_force(lwr, make):
    """Two contacts (hand with a tool offset, a point off the elbow link's axis): τ_ext = Σ Jᵀ F,
    with J from the controllers' pinocchio model (for pybullet an independent computation)."""
    backend = make(lwr)
    assert np.array_equal(backend.external_torque(), np.zeros(7))  # nothing acted yet
    offset = np.array([0.02, -0.01, 0.04])  # in the elbow link frame, m
    R4 = lwr.link_poses(Q)["lwr_link_4"][1]
    p_elbow = lwr.elbow_position(Q) + R4 @ offset
    p_hand = lwr.frame_position(Q, "lwr_flange")
    F_elbow, F_hand = np.array([4.0, -7.0, 2.5]), np.array([-3.0, 1.0, 6.0])
    backend.apply_external_force("lwr_link_4", p_elbow, F_elbow)
    backend.apply_external_force("lwr_flange", p_hand, F_hand)
    backend.step(lwr.gravity(Q))
    expected = lwr.point_jacobian(Q, "lwr_link_4", offset).T @ F_elbow
    expected += lwr.point_jacobian(Q, "lwr_flange").T @ F_hand
    assert np.abs(backend.external_torque() - expected).max() < 1e-9
    # By hand for the first joint (axis z through the origin): τ₁ = ẑ · Σ p × F.
    tau1 = np.cross(p_elbow, F_elbow)[2] + np.cross(p_hand, F_hand)[2]
    assert backend.external_torque()[0] == pytest.approx(tau1, abs=1e-9)
    backend.step(lwr.gravity(backend.state().q))  # forces last one step only
    assert np.array_equal(backend.external_torque(), np.zeros(7))
    backend.close()


@pytest.mark.parametrize("make", [_kinematic, _pybullet], ids=["kinematic", "pybullet"])
def test_bad_commands_are_named(lwr, make):
    backend = make(lwr)
    with pytest.raises(BackendError, match=r"torque command must have shape \(7,\)"):
        backend.step(np.zeros(6))
    with pytest.raises(BackendError, match="unknown link 'nose'"):
        backend.apply_external_force("nose", np.zeros(3), np.zeros(3))
    with pytest.raises(BackendError, match=r"force must have shape \(3,\)"):
        backend.apply_external_force("lwr_flange", np.zeros(3), np.zeros(2))
    with pytest.raises(BackendError, match=r"joint posture must have shape \(7,\)"):
        backend.reset(np.zeros(3))
    assert backend.t == 0.0  # nothing stepped
    backend.close()


def test_an_incomplete_backend_cannot_be_made():
    class NoTorqueSensor(RobotBackend):
        dt = property(lambda self: 1e-3)
        t = property(lambda self: 0.0)
        nq = property(lambda self: 7)

        def state(self) -> JointState:
            return JointState(0.0, np.zeros(7), np.zeros(7))

        def step(self, tau: np.ndarray) -> None:
            pass

        def reset(self, q: np.ndarray) -> None:
            pass

        def close(self) -> None:
            pass

    with pytest.raises(TypeError, match="external_torque"):
        NoTorqueSensor()  # type: ignore[abstract]

    class NoForces(SimulatedBackend, NoTorqueSensor):
        def external_torque(self) -> np.ndarray:
            return np.zeros(7)

    with pytest.raises(TypeError, match="apply_external_force"):
        NoForces()  # type: ignore[abstract]


def test_study_arm_takes_a_backend(lwr):
    arm = PhysicsArm(lwr, lwr.home, backend=KinematicBackend(lwr, dt=2e-3))
    assert arm.steps == 5 and arm.period_s == pytest.approx(0.01)
    dq = np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(50):
        arm.command(dq)
    # the joint-impedance controller drags joint 1 along at 0.2 rad/s, with a small lag
    assert arm.q()[0] == pytest.approx(0.1, abs=0.01)
    assert np.abs(arm.q()[1:] - lwr.home[1:]).max() < 1e-3
    arm.close()
