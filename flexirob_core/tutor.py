"""The virtual tutor: a scripted person who teaches a scene through forces only (SPEC §4, §8).

For each training area the tutor does what the paper's tutor did on the real LWR:

1. grabs the robot by the hand and the elbow and drags it — the pull switches the robot to
   gravity compensation — until the hand is at the area's centre and the elbow where the
   area's posture constraint wants it (the scene's reference posture, :mod:`posture`);
2. lets go and waits: the robot stops moving, the interaction controller switches to
   impedance mode and recording starts at that posture q_init;
3. moves the hand along a helix covering the area (radius and height from the area box),
   pulling only on the hand, so the elbow stays as the impedance mode's null-space stiffness
   keeps it;
4. presses "finish area".

Nothing sets joint angles: every sample comes out of the physics under the tutor's forces.
Handle springs are the browser's (capped at 60 N); to make the hand follow the helix against
the impedance spring, the tutor leads its handle by the force that spring needs, as a person
pushes harder the further the hand is from where the robot wants it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import FlexirobError
from .interaction_controller import Mode
from .posture import reference_posture
from .workcell import WorkCell


class TutorError(FlexirobError):
    """The tutor could not get the robot into the wanted mode or posture."""


@dataclass(frozen=True)
class TutorScript:
    """Timing and geometry of the tutor's gestures (m, s)."""

    drag_speed: float = 0.25  # m/s, handle speed while dragging to an area
    settle_timeout: float = 6.0  # s to wait for the arm to arrive / for impedance mode
    arrive_tol_hand: float = 0.015  # m
    arrive_tol_elbow: float = 0.03  # m
    helix_turns: float = 3.0
    helix_duration: float = 24.0  # s for the whole helix
    helix_margin: float = 0.015  # m kept inside the area box
    approach_s: float = 1.5  # s to move from the centre onto the helix start
    helix_phase: float = 0.0  # rad, where on the circle the helix starts


class VirtualTutor:
    """Teaches the areas of ``cell.scene`` one after another (module docstring)."""

    def __init__(self, cell: WorkCell, script: TutorScript | None = None,
                 progress: Callable[[str], None] | None = None) -> None:
        if cell.scene is None:
            raise TutorError("the virtual tutor needs a scene with training areas")
        self.cell = cell
        self.script = script or TutorScript()
        self.progress = progress or (lambda message: None)

    def teach_all(self) -> None:
        for name in self.cell.scene.training_areas:
            self.teach_area(name)

    def teach_area(self, name: str) -> None:
        cell, robot = self.cell, self.cell.robot
        q_ref = reference_posture(robot, cell.scene, name)
        hand_goal, elbow_goal = robot.fk_ee(q_ref), robot.elbow_position(q_ref)
        self.progress(f"area {name}: dragging the arm into the taught posture")
        self._drag_to(hand_goal, elbow_goal)
        cell.release_all()
        cell.next_area_name = name
        self._wait_for(Mode.IMPEDANCE, f"area {name}: the robot did not switch to impedance mode")
        self.progress(f"area {name}: recording a helix")
        self._helix(cell.scene.area(name), robot.fk_ee(cell.state.q))
        cell.interaction.finish_area()
        cell.next_area_name = None
        cell.run(0.2)

    # --- gestures ------------------------------------------------------------------------------
    def _drag_to(self, hand_goal: np.ndarray, elbow_goal: np.ndarray) -> None:
        cell, s = self.cell, self.script
        hand0, elbow0 = cell.handle_position("hand"), cell.handle_position("elbow")
        duration = max(np.linalg.norm(hand_goal - hand0), np.linalg.norm(elbow_goal - elbow0)) / s.drag_speed
        steps = max(1, int(duration / cell.plant.dt))
        for k in range(1, steps + 1):
            a = _smoothstep(k / steps)
            cell.set_handle("hand", hand0 + a * (hand_goal - hand0))
            cell.set_handle("elbow", elbow0 + a * (elbow_goal - elbow0))
            cell.step()
        deadline = cell.t + s.settle_timeout
        while cell.t < deadline:
            cell.run(0.05)
            near = (np.linalg.norm(cell.handle_position("hand") - hand_goal) < s.arrive_tol_hand
                    and np.linalg.norm(cell.handle_position("elbow") - elbow_goal) < s.arrive_tol_elbow)
            if near and np.linalg.norm(cell.state.dq) < 0.05:
                return
        raise TutorError(f"the arm did not arrive at the taught posture within {s.settle_timeout:g} s")

    def _wait_for(self, mode: Mode, message: str) -> None:
        deadline = self.cell.t + self.script.settle_timeout
        while self.cell.mode is not mode:
            if self.cell.t > deadline:
                raise TutorError(f"{message} within {self.script.settle_timeout:g} s (mode: {self.cell.mode.value})")
            self.cell.run(0.01)

    def _helix(self, area, x0: np.ndarray) -> None:
        cell, s = self.cell, self.script
        lo, hi = area.min + s.helix_margin, area.max - s.helix_margin
        centre = (lo + hi) / 2.0
        radius = 0.5 * float(min(hi[0] - lo[0], hi[1] - lo[1]))
        k_imp = cell.interaction.control.k_x  # the impedance the hand works against (N/m)
        k_handle = cell.spring.stiffness

        def helix(u: float) -> np.ndarray:  # u ∈ [0, 1]
            angle = s.helix_phase + 2 * np.pi * s.helix_turns * u
            return np.array([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle),
                             lo[2] + (hi[2] - lo[2]) * u])

        approach = int(s.approach_s / cell.plant.dt)
        steps = int(s.helix_duration / cell.plant.dt)
        start = helix(0.0)
        for k in range(approach + steps):
            if k < approach:
                target = x0 + _smoothstep(k / approach) * (start - x0)
            else:
                target = helix((k - approach) / steps)
            # Lead the handle by the force the impedance spring needs at the target.
            cell.set_handle("hand", target + (k_imp / k_handle) * (target - x0))
            cell.step()
            if cell.mode is not Mode.IMPEDANCE:
                raise TutorError(f"recording stopped during the helix (mode: {cell.mode.value})")
        cell.set_handle("hand", None)


def _smoothstep(a: float) -> float:
    return a * a * (3.0 - 2.0 * a)
