"""A scripted student: teaches through what the page shows — the handles' squares at pixels
projected from the tab's camera, the panel's text and buttons. No server shortcut moves the arm
or records anything; the status JSON is read only where a person would look at the page (the
hand's and squares' positions on screen, the panel's numbers) and for the measurements.

It counts its drags (mouse button down → up) and the simulated seconds each area took.
"""

from __future__ import annotations

import re
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from .helpers import ServerProcess, camera_axes, canvas_size, handle_grip, project

#: Handle displacement while recording (m): the hand, held by impedance mode, moves ≈ 55 % of it.
WIGGLE_M = 0.06


@dataclass
class AreaLog:
    name: str
    drags: int = 0
    discards: int = 0
    t_start: float = 0.0  # simulated s at the area's first drag
    t_end: float = 0.0  # simulated s when it was finished
    quality: dict = field(default_factory=dict)

    @property
    def sim_seconds(self) -> float:
        return self.t_end - self.t_start


class Student:
    def __init__(self, server: ServerProcess, page, client: str) -> None:
        self.server, self.page, self.client = server, page, client
        self.drags = 0

    # -- what the page shows ------------------------------------------------------------------
    def panel(self) -> str:
        """The side panel's text (guide, state, feedback, counts)."""
        return self.page.inner_text("body")

    def wait_text(self, pattern: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while True:
            text = self.panel()
            if re.search(pattern, text):
                return text
            if time.monotonic() > deadline:
                raise AssertionError(f"the page never showed {pattern!r}; it shows: {text[:1500]}")
            time.sleep(0.2)

    def hand_feedback(self) -> tuple[bool, bool]:
        """(hand inside the area's box, posture ✓) as the panel says it."""
        text = self.panel()
        m = re.search(
            r"Hand: (in the \w+ area's box|[^\n]*?to get into the \w+ area's box)[^\n]*? · posture (✓|✗)", text
        )
        assert m, f"no hand feedback in the panel: {text[:800]}"
        return m.group(1).startswith("in the "), m.group(2) == "✓"

    # -- moving the arm -------------------------------------------------------------------------
    def drag(self, handle: str, deltas, hold_s: float = 0.0, step_s: float = 0.0, until=None) -> None:
        """Grab ``handle``'s square ("hand", "elbow", "floor") and move it by each world offset in
        turn (projected: the square moves in its plane), then hold — ``hold_s``, or until
        ``until(status)`` (at most 4 s) — and let go."""
        (gx, gy), grip = handle_grip(self.server, self.page, self.client, handle)
        s = self.server.status()
        w, h = canvas_size(self.page)
        self.page.mouse.move(gx, gy)
        time.sleep(0.1)
        self.page.mouse.down()
        self.drags += 1
        for d in deltas:
            x, y = project(s, self.client, grip + np.asarray(d, float), w, h)
            self.page.mouse.move(x, y)
            if step_s:
                time.sleep(step_s)
        grabbed = self.server.status()["forces"].get("grab", 0.0)
        assert grabbed == 0.0, f"the press on the {handle} square also grabbed the link behind it ({grabbed:.1f} N)"
        if until is not None:
            deadline = time.monotonic() + 4.0
            while time.monotonic() < deadline and not until(self.server.status()):
                time.sleep(0.1)
        time.sleep(hold_s)
        self.page.mouse.up()

    def near(self, target, tol: float):
        return lambda s: float(np.linalg.norm(np.asarray(s["hand"]) - target)) < tol

    def hand_in_plane(self, target: np.ndarray, hold_s: float = 0.3) -> None:
        """Drag the hand's square toward ``target``'s place in the plane facing the camera."""
        s = self.server.status()
        _, r, u = camera_axes(s, self.client)
        d = np.asarray(target, float) - np.asarray(s["hand"], float)
        d_plane = (d @ r) * r + (d @ u) * u
        goal = np.asarray(s["hand"], float) + d_plane
        self.drag("hand", [k / 4 * d_plane for k in range(1, 5)], hold_s=hold_s, until=self.near(goal, 0.02))

    def hand_on_floor(self, target: np.ndarray, hold_s: float = 0.3) -> None:
        """Drag the hand's floor handle: the hand goes to ``target``'s x, y at its present height."""
        s = self.server.status()
        d = np.asarray(target, float) - np.asarray(s["hand"], float)
        d[2] = 0.0
        goal = np.asarray(s["hand"], float) + d
        self.drag("floor", [k / 4 * d for k in range(1, 5)], hold_s=hold_s, until=self.near(goal, 0.015))

    def lift_elbow(self, up_m: float = 0.15) -> None:
        s = self.server.status()
        _, _, u = camera_axes(s, self.client)
        e0 = np.asarray(s["elbow"], float)
        self.drag(
            "elbow",
            [k / 4 * up_m * u for k in range(1, 5)],
            until=lambda s: np.asarray(s["elbow"])[2] - e0[2] > 0.6 * up_m * u[2],
        )

    def wiggle(self) -> None:
        """A figure of eight of the hand around where recording began, in the screen plane, then
        on the floor (depth); the hand, held by impedance mode, moves about half as far."""
        s = self.server.status()
        _, r, u = camera_axes(s, self.client)
        th = np.linspace(0, 2 * np.pi, 17)[1:]
        self.drag("hand", [WIGGLE_M * (np.sin(a) * r + 0.7 * np.sin(2 * a) * u) for a in th])
        ex, ey = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
        self.drag("floor", [WIGGLE_M * (np.sin(a) * ex + 0.7 * np.sin(2 * a) * ey) for a in th])

    # -- one area -------------------------------------------------------------------------------
    def drop_open(self, log: AreaLog) -> None:
        """Discard an area that started recording at the wrong moment (the open one: no question)."""
        if self.server.status()["mode"] != "impedance":
            return
        self.page.get_by_role("button", name="Discard last area").click()
        log.discards += 1
        self.server.wait_for(lambda s: s["mode"] != "impedance", 10, "the open area to be dropped")

    def colliding(self) -> bool:
        return "⚠ collision" in self.panel()

    def near_contact(self) -> bool:
        """The panel says recording waits because a link touches or nearly touches an obstacle."""
        return bool(re.search(r"Not recording: [^\n]*(touches the|mm from the)", self.panel()))

    def teach_area(self, name: str, box_min, box_max, via=None, attempts: int = 5) -> AreaLog:
        """Teach ``name`` (its box as drawn): set the height outside the box, slide the hand in
        on the floor handle, let go (recording starts in the box), wiggle, finish."""
        lo, hi = np.asarray(box_min, float), np.asarray(box_max, float)
        centre = (lo + hi) / 2
        log = AreaLog(name, t_start=self.server.status()["t"])
        d0 = self.drags
        if via is not None:
            self.hand_in_plane(np.asarray(via, float))
        for attempt in range(attempts):
            self.drop_open(log)
            _, ok = self.hand_feedback()
            if not ok or (self.colliding() and attempt < 2) or self.near_contact():
                self.lift_elbow()  # a link touches (or nearly): the panel says recording waits
                self.drop_open(log)  # a pause in the box may have started recording: not here
            hand = np.asarray(self.server.status()["hand"], float)
            if abs(hand[2] - centre[2]) > 0.02 or self.server.status()["mode"] == "holding":
                # The height first (outside the box nothing records), in the plane facing the camera.
                self.hand_in_plane(np.array([hand[0], hand[1], centre[2]]))
                self.drop_open(log)
            hand = np.asarray(self.server.status()["hand"], float)
            if float(np.linalg.norm((hand - centre)[:2])) > 0.02:
                self.hand_on_floor(centre)  # then slide in on the floor handle, at that height
            s = self.server.wait_for(lambda s: s["mode"] in ("impedance", "holding"), 20, "the arm to settle")
            _, ok = self.hand_feedback()
            dist = float(np.linalg.norm(np.asarray(s["hand"]) - centre))
            near = dist < 0.02  # recording that starts off-centre leaves the box while wiggling: start again
            print(
                f"student {name} attempt {attempt}: {s['mode']}, {dist * 100:.1f} cm from the centre, "
                f"posture {'ok' if ok else 'not ok'}, {'colliding' if self.colliding() else 'clear'}",
                file=sys.stderr,
            )
            # A collision at the start is fixed twice by lifting the elbow; after that its
            # samples are flagged (kept, not trained on) and the student goes on.
            if s["mode"] == "impedance" and near and ok and (attempt >= 2 or not self.colliding()):
                break
        else:
            raise AssertionError(f"{name}: no good recording in the box after {attempts} attempts")
        self.wait_text(rf"Recording {name}:", 10)
        for _ in range(8):
            self.wiggle()
            if self.server.status()["sample_count"] >= 120:
                break
        self.page.get_by_role("button", name="Finish area").first.click()
        dialog = self.page.get_by_role("dialog")
        dialog.get_by_text("Finish this area?").wait_for(timeout=10_000)
        dialog.get_by_role("button", name="Finish area").click()
        s = self.server.wait_for(lambda s: any(a["name"] == name for a in s["areas"]), 10, f"{name} finished")
        log.t_end = s["t"]
        log.drags = self.drags - d0
        log.quality = next(a for a in s["teaching"]["areas"] if a["name"] == name)
        return log
