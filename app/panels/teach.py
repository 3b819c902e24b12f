"""Teach panel: a short guide, what the arm does now in words, live teaching feedback, the
commands (finish / discard / undo / reset / back to the previous session / teach from this
tab), and sliders that move the arm without dragging.

Feedback (``status["teaching"]``, see :meth:`TeachingApp.app_status`): the area the hand is in
and its constraint in words with ✓/✗ (and what is missing), why nothing records, and the counts
of samples taken outside the box or while colliding (kept but not trained on). Finishing an area
and discarding a finished one ask first (a modal in the tab that clicked); a discarded area
comes back with *Undo*; after a scene switch the previous session is one click away.

The sliders (WCAG 2.5.7, a single-pointer alternative to dragging) never set joints: each one
pulls hand, elbow and wrist by the handle springs toward where they would be
(:meth:`TeachingApp.pull_joint`, :meth:`TeachingApp.pull_swivel`), and the simulated arm follows
in gravity compensation; recording starts after the pull ends and the arm is still.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import viser

from flexirob_core.errors import FlexirobError

from ..status import StatusJSON
from . import run_command

if TYPE_CHECKING:
    from ..scene_view import SceneView
    from ..teaching_app import TeachingApp

#: What the arm does now, in the user's words (keyed by the interaction mode).
STATE_TEXT = {
    "holding": "The arm is held still. Drag the orange square (hand) or the blue one (elbow), or press on the arm itself and drag, to move it.",
    "gravity_compensation": "The arm follows you. In an area's box, let go and keep it still for a second to start recording.",
    "impedance": "Recording: wiggle the hand around inside the area's box (small moves); then *Finish area*.",
    "training": "The network is training. You can move the arm; nothing is recorded until training ends.",
    "executing": "The robot is executing a trajectory.",
}
JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")  # A7 turns the flange only: no handle point moves with it
LIMITS_DEG = (170, 120, 170, 120, 170, 120)
SLIDER_FOLLOW_S = 1.0  # s between two updates of the sliders from the arm


def next_step(status: StatusJSON) -> str:
    """The guide's "what to do next", from the status."""
    t = status["teaching"]
    areas = {a["name"] for a in status["areas"]}
    todo = [n for n in t.get("scene_areas", []) if n not in areas]
    if status["mode"] == "impedance":
        return (
            "Wiggle the hand inside the box with small drags (the count of samples grows); keep the posture ✓; "
            "then press **Finish area**."
        )
    if status["mode"] == "gravity_compensation":
        why = t.get("why_not_recording") or ""
        if "outside every area" in why:
            return f"Not in a box yet: {why}."
        return "Let go and keep the arm still: recording starts after a second."
    if todo:
        return (
            f"Move the hand into the **{todo[0]}** area's box (it lights up) with the posture "
            f"**{t.get('scene_constraints', {}).get(todo[0], '')}** (✓ in the panel), then let go and keep still."
        )
    if not status["trained"]:
        return "Every area is taught: press **Train network** (Train panel)."
    return "Trained: draw a path on the drawing pad (Execute panel) and press *Execute* under it."


class TeachPanel:
    def __init__(self, server: viser.ViserServer, app: TeachingApp, view: SceneView) -> None:
        self.app = app
        gui = server.gui
        self._guide_on = True
        with gui.add_folder("Teach"):
            self.guide = gui.add_markdown("")
            self.hide_guide = gui.add_button("Got it — hide the guide")
            self.scene = gui.add_dropdown("Scene", app.scene_names(), initial_value=app.scene_name)
            self.status = gui.add_markdown("…")
            self.finish = gui.add_button("Finish area")
            self.discard = gui.add_button("Discard last area")
            self.undo = gui.add_button("Undo discard", disabled=True)
            self.previous = gui.add_button("Back to the previous session", visible=False)
            self.reset = gui.add_button("Reset robot")
            self.take = gui.add_button("Teach from this tab", hint="moves from this tab are recorded")
        with gui.add_folder("Move the arm without dragging", expand_by_default=False):
            gui.add_markdown(
                "<small>Each slider pulls the arm by springs (it never sets a joint); the arm follows, "
                "and recording starts once it is still.</small>"
            )
            self.sliders = [
                gui.add_slider(f"{j} (°)", min=-lim, max=lim, step=1, initial_value=0)
                for j, lim in zip(JOINTS, LIMITS_DEG, strict=True)
            ]
            self.swivel = gui.add_slider(
                "Elbow swivel (°)", min=-180, max=180, step=1, initial_value=0, hint="0 up, +90 left, −90 right"
            )
        self._last: str | None = None
        self._last_guide: str | None = None
        self._sliders_at = 0.0  # monotonic time the sliders last followed the arm

        @self.scene.on_update
        def _(event) -> None:
            if event.client is None or self.scene.value == app.scene_name:
                return
            self._confirm(
                event,
                "Switch scene?",
                f"Switching to scene {self.scene.value} starts afresh. The current session is kept, and "
                "*Back to the previous session* brings it back.",
                "Switch",
                lambda: app.switch_scene(self.scene.value),
                on_cancel=lambda: setattr(self.scene, "value", app.scene_name),
            )

        self.hide_guide.on_click(lambda e: self._hide_guide())
        self.finish.on_click(self._finish)
        self.discard.on_click(self._discard)
        self.undo.on_click(lambda e: run_command(e, app.undo_discard, "Area back"))
        self.previous.on_click(lambda e: run_command(e, app.restore_previous, "Previous session back"))
        self.reset.on_click(lambda e: run_command(e, app.reset))
        self.take.on_click(lambda e: run_command(e, lambda: app.take_over(int(e.client_id or 0)), "This tab teaches"))
        for j, slider in enumerate(self.sliders):
            self._wire_joint(j, slider)

        @self.swivel.on_update
        def _(event) -> None:
            if event.client is not None:
                run_command(event, lambda: app.pull_swivel(event.client_id, math.radians(self.swivel.value)))

    def _wire_joint(self, j: int, slider: Any) -> None:
        app = self.app

        @slider.on_update
        def _(event) -> None:
            if event.client is not None:  # None: the panel itself following the arm
                run_command(event, lambda: app.pull_joint(event.client_id, j, math.radians(slider.value)))

    def _hide_guide(self) -> None:
        self._guide_on = False
        self.guide.visible = False
        self.hide_guide.visible = False

    # -- confirmations ----------------------------------------------------------------------------
    def _confirm(
        self,
        event: Any,
        title: str,
        text: str,
        yes: str,
        action: Callable[[], object],
        on_cancel: Callable[[], None] | None = None,
        success: str | None = None,
    ) -> None:
        """Ask the clicking tab first (a modal); run ``action`` on *yes*."""
        client = event.client
        if client is None:
            return
        with client.gui.add_modal(title) as modal:
            client.gui.add_markdown(text)
            ok = client.gui.add_button(yes, color="red" if yes.startswith("Discard") else None)
            no = client.gui.add_button("Cancel")

        @ok.on_click
        def _(e) -> None:
            modal.close()
            run_command(e, action, success)

        @no.on_click
        def _(e) -> None:
            modal.close()
            if on_cancel is not None:
                on_cancel()

    def _finish(self, event: Any) -> None:
        try:
            summary = self.app.area_summary()
        except FlexirobError as exc:  # nothing is being recorded: say so
            if event.client is not None:
                event.client.add_notification("Not possible now", str(exc), color="red", auto_close_seconds=6.0)
            return
        self._confirm(
            event,
            "Finish this area?",
            f"{summary[0].upper()}{summary[1:]}.",
            "Finish area",
            self.app.finish_area,
            success="Area finished",
        )

    def _discard(self, event: Any) -> None:
        status = self.app.status()
        if status["mode"] == "impedance":  # the open area: nothing finished is lost
            run_command(event, self.app.discard, "Discarded")
            return
        if not status["areas"]:
            run_command(event, self.app.discard)  # says there is nothing to discard
            return
        last = status["areas"][-1]["name"]
        self._confirm(
            event,
            "Discard this area?",
            f"Discard the finished {self.app.area_summary(last)}? *Undo discard* brings it back.",
            "Discard area",
            self.app.discard,
            success="Discarded",
        )

    # -- refresh ------------------------------------------------------------------------------------
    def refresh(self, status: StatusJSON) -> None:
        if tuple(status["scenes"]) != tuple(self.scene.options):  # a loaded session brought its own scene
            self.scene.options = tuple(status["scenes"])  # type: ignore[misc]
        if self.scene.value != status["scene"]:
            self.scene.value = status["scene"]  # type: ignore[misc]  # settable at run time (viser 1.1 types say read-only)
        t = status["teaching"]
        mode = status["mode"]
        lines = [f"**Now:** {STATE_TEXT.get(mode, '')}"]
        if t:
            mark = "✓" if t["ok"] else "✗"
            # In 5 cm steps: a number that changes at every frame of a drag would re-render the panel.
            where = "in" if t["inside"] else f"{max(5, 5 * round(t['distance_m'] * 20)):.0f} cm outside"
            posture = f"**{mark} {t['constraint']}**" + ("" if t["ok"] else f" — {'; '.join(t['problems'])}")
            lines.append(f"**Hand:** {where} the **{t['area']}** area · posture {posture}")
            # Always the same lines (a line that comes and goes would shift the panels below).
            why = t["why_not_recording"] if mode != "holding" else None
            lines.append(
                f"**Not recording:** {why}" if why else "**Recording rule:** let go in an area's box and keep still"
            )
        if mode == "impedance":
            n = status["sample_count"]
            pct = f" · {100.0 * t['meets'] / n:.0f} % meet the posture" if t and n else ""
            lines.append(
                f"**Recording {status['recording_area']}:** **{n} samples** · {t.get('outside', 0)} outside the box · "
                f"{t.get('colliding', 0)} while colliding{pct}"
            )
        else:
            lines.append(f"**Samples in the current area:** {status['sample_count']}")
        if t and t.get("areas"):
            done = "; ".join(
                f"{a['name']} {a['samples']} ({a['outside']} outside, {a['colliding']} colliding, "
                f"{a['meets_pct']:.0f} % posture ✓, {a['trained_on']} trained on)"
                for a in t["areas"]
            )
            lines.append(f"**Finished areas:** {done}")
        else:
            lines.append("**Finished areas:** none yet")
        if status["colliding_links"]:
            lines.append(
                f"⚠ **collision:** {', '.join(status['colliding_links'])} ↔ {', '.join(status['colliding_obstacles'])}"
            )
        else:
            lines.append("No collision.")
        text = "  \n".join(lines)
        if text != self._last:
            self._last = text
            self.status.content = text
        undo = t.get("undo") if t else None
        self.undo.disabled = undo is None
        self.undo.label = f"Undo discard ({undo})" if undo else "Undo discard"
        prev = t.get("previous") if t else None
        self.previous.visible = prev is not None
        if prev is not None:
            self.previous.label = f"Back to the previous session (scene {prev})"
        if self._guide_on:
            guide = f"**Guide — next:** {next_step(status)}"
            if guide != self._last_guide:
                self._last_guide = guide
                self.guide.content = guide
        now = time.monotonic()
        if status["drag_owner"] is None and now - self._sliders_at >= SLIDER_FOLLOW_S:
            # Follow the arm, at most once a second (each changed value is a GUI message and a
            # re-render in every tab; the value setter skips unchanged values).
            self._sliders_at = now
            q = status["q"]
            for slider, v in zip(self.sliders, q, strict=False):
                slider.value = round(math.degrees(v))  # type: ignore[misc]
            if t and "swivel" in t:
                self.swivel.value = round(math.degrees(t["swivel"]))  # type: ignore[misc]
