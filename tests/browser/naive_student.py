"""A naive student: knows nothing of the scene — no box, obstacle or posture coordinates — and
follows only the page: the guide's and the panel's words and its buttons.

For each area the guide names, it presses *Bring the hand to the … area*, reads the posture the
panel asks for and what is wrong ("✗ elbow right — the elbow is up, not right"), sets the
*Elbow swivel* slider the way its hint says (0 up, +90 left, −90 right), lets the arm record,
wiggles the red hand square with the mouse in small circles (pixels, where the page draws it),
and presses *Finish area*. If the panel says something touches, it turns the swivel further.

The server's status is read only for the measurements (simulated time, for the log) and to find
where the page draws the red square (the pixel a person sees, from the tab's camera); every
decision comes from the page's text. It counts drags (mouse button down → up), slider settings, button presses and
discards per area, and the simulated seconds from the area's first action to its finish.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import asdict, dataclass, field

from .helpers import ServerProcess, handle_grip

#: The swivel slider's hint: "0 up, +90 left, −90 right" (down is ±180).
SWIVEL_FOR = {"up": 0, "left": 90, "right": -90, "down": 180}
WANTED_SAMPLES = 15  # the student wiggles until the panel shows this many samples (at most 4 wiggles)


@dataclass
class NaiveAreaLog:
    name: str
    drags: int = 0
    slider_moves: int = 0
    presses: int = 0
    discards: int = 0
    sim_seconds: float = 0.0
    samples: int = 0
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return asdict(self)


class NaiveStudent:
    def __init__(self, server: ServerProcess, page, client: str) -> None:
        self.server, self.page, self.client = server, page, client

    # -- reading the page ---------------------------------------------------------------------------
    def text(self) -> str:
        return self.page.inner_text("body")

    def wait_text(self, pattern: str, timeout: float) -> re.Match:
        deadline = time.monotonic() + timeout
        while True:
            m = re.search(pattern, self.text())
            if m:
                return m
            if time.monotonic() > deadline:
                raise AssertionError(f"the page never showed {pattern!r}; it shows: {self.text()[:1800]}")
            time.sleep(0.25)

    def next_area(self) -> str | None:
        """The area the guide says to teach next, or None once it says to train."""
        m = self.wait_text(r"Guide — next:([^\n]*)", 10)
        guide = m.group(1)
        if "Train network" in guide or "Trained" in guide:
            return None
        a = re.search(r"Bring the hand to the (\w+) area|the (\w+) box", guide)
        return None if a is None else (a.group(1) or a.group(2))

    def posture(self) -> tuple[bool, str, str]:
        """(✓, the wanted posture in words, what is wrong) from the panel's Hand line."""
        m = self.wait_text(r"Hand: [^\n]*? · posture (✓|✗) ([^\n—]+?)(?: — ([^\n]*))?\n", 10)
        return m.group(1) == "✓", m.group(2).strip(), (m.group(3) or "").strip()

    def hand_in_box(self, area: str) -> bool:
        return bool(re.search(rf"Hand: in the {area} area's box", self.text()))

    def now(self) -> str:
        return self.wait_text(r"Now: ([^\n]*)", 10).group(1)

    def not_recording(self) -> str:
        m = re.search(r"Not recording: ([^\n]*)", self.text())
        return m.group(1) if m else ""

    def samples(self) -> int:
        m = re.search(r"Recording \w+: (\d+) samples?", self.text())
        return int(m.group(1)) if m else 0

    # -- acting ---------------------------------------------------------------------------------------
    def press(self, name: str, log: NaiveAreaLog) -> None:
        self.page.get_by_role("button", name=name).first.click()
        log.presses += 1

    def set_swivel(self, degrees: int, log: NaiveAreaLog) -> None:
        folder = self.page.get_by_text("Move the arm without dragging")
        row = self.page.locator("div.mantine-Flex-root", has=self.page.get_by_text("Elbow swivel (°)", exact=True))
        if not row.last.is_visible():
            folder.first.click()
            row.last.wait_for(timeout=5000)
        box = row.last.locator("input.mantine-NumberInput-input")
        box.fill(str(int(degrees)))
        box.press("Enter")
        log.slider_moves += 1

    def wiggle(self, log: NaiveAreaLog, radius_px: float = 28.0, seconds: float = 2.0) -> None:
        """Grab the red hand square where the page draws it and circle it by ``radius_px``."""
        (gx, gy), _ = handle_grip(self.server, self.page, self.client, "hand")
        mouse = self.page.mouse
        mouse.move(gx, gy)
        time.sleep(0.1)
        mouse.down()
        log.drags += 1
        n = int(seconds / 0.05)
        for k in range(1, n + 1):
            a = 2 * math.pi * 2 * k / n  # two turns
            mouse.move(gx + radius_px * math.sin(a), gy - radius_px * (1 - math.cos(a)) / 2)
            time.sleep(0.05)
        mouse.move(gx, gy)
        time.sleep(0.2)
        mouse.up()

    # -- one area ---------------------------------------------------------------------------------------
    def teach(self, area: str) -> NaiveAreaLog:
        log = NaiveAreaLog(area)
        t0 = self.server.status()["t"]
        self.press(f"Bring the hand to the {area} area", log)
        deadline = time.monotonic() + 60
        while not self.hand_in_box(area) or "follows you" in self.now():
            if time.monotonic() > deadline:
                raise AssertionError(f"the hand never got into the {area} box: {self.text()[:1500]}")
            time.sleep(0.3)
        # Shape the posture the panel asks for with the swivel slider, turning further if it touches.
        extra = 0
        for _attempt in range(5):
            ok, wanted, _ = self.posture()
            why = self.not_recording()
            if "Recording" in self.now():
                break
            side = next((w for w in ("left", "right", "up", "down") if f"elbow {w}" in wanted), None)
            touching = "touches" in why or "mm from" in why
            if ok and not touching:
                self._wait_settled(20)
                continue
            target = SWIVEL_FOR.get(side or "")
            if target is None:  # "elbow below 0.45 m": turning the elbow to the side lowers it
                target = -90
            if touching:
                extra += 25 if target >= 0 else -25
                log.notes.append(f"touching: {why[:80]}")
            self.set_swivel(max(-180, min(180, target + extra)), log)
            self._wait_settled(30)
        self.wait_text(r"Now: Recording", 40)
        for _ in range(4):
            if self.samples() >= WANTED_SAMPLES:
                break
            self.wiggle(log)
            time.sleep(0.5)
        log.samples = self.samples()
        self.press("Finish area", log)
        self.page.get_by_role("dialog").get_by_role("button", name="Finish area").click()
        self.wait_text(rf"Finished areas: [^\n]*{area} ", 20)
        log.sim_seconds = self.server.status()["t"] - t0
        return log

    def _wait_settled(self, timeout: float) -> None:
        """Until the page says the arm records, or is held still again (the slider's pull ended)."""
        deadline = time.monotonic() + timeout
        time.sleep(1.0)
        while time.monotonic() < deadline:
            now = self.now()
            if "Recording" in now or "held still" in now:
                return
            time.sleep(0.3)
