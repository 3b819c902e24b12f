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
from ..wording import move_words
from . import run_command

if TYPE_CHECKING:
    from ..scene_view import SceneView
    from ..teaching_app import TeachingApp

#: What the arm does now, in the user's words (keyed by the interaction mode).
STATE_TEXT = {
    "holding": "The arm is held still. Drag the red square by the hand or the blue square by the elbow, or press on the arm itself and drag, to move it.",
    "gravity_compensation": "The arm follows you. In an area's box, let go and keep it still for a second to start recording.",
    "impedance": "Recording: wiggle the hand around inside the area's box (small moves); then *Finish area*.",
    "training": "The network is training. You can move the arm; nothing is recorded until training ends.",
    "executing": "The robot is executing a trajectory.",
}
BRING_SLOTS = ("left", "middle", "right")  # a scene has at most these three training areas
BRING_HINT = "pulls the hand into the box's centre by its spring (drag to stop it); then shape the posture"
JOINTS = ("A1", "A2", "A3", "A4", "A5", "A6")  # A7 turns the flange only: no handle point moves with it
LIMITS_DEG = (170, 120, 170, 120, 170, 120)
SLIDER_FOLLOW_S = 1.0  # s between two updates of the sliders from the arm
PENDING_S = 120.0  # s a scene-switch dialog keeps the dropdown on the scene it asks about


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
    why = t.get("why_not_recording") or ""
    if status["mode"] == "gravity_compensation":
        if "outside every area" in why:
            return f"Not in a box yet: {why}."
        if why.startswith("you are holding"):
            return "Let go and keep the arm still: recording starts after a second."
        return f"{why[:1].upper()}{why[1:]}." if why else "Keep the arm still: recording starts after a second."
    if status["mode"] == "holding" and why and not why.startswith("move the arm into the posture"):
        return f"{why[:1].upper()}{why[1:]}."  # e.g. the arm touches something, or the posture is to shape
    if todo:
        want = t.get("scene_constraints", {}).get(todo[0], "")
        if t.get("area") == todo[0] and t.get("inside"):
            if t.get("ok"):
                return f"The hand is in the **{todo[0]}** box with the posture ✓: let go and keep still to record."
            return (
                f"The hand is in the **{todo[0]}** box: now shape the posture **{want}** — drag the blue elbow "
                "square, or use *Elbow swivel* under *Move the arm without dragging* — until it shows ✓."
            )
        return (
            f"Press **Bring the hand to the {todo[0]} area** (or drag the hand into its box), then shape the "
            f"posture **{want}** (✓ in the panel), then let go and keep still."
        )
    if not status["trained"]:
        return "Every area is taught: press **Train network** (Train panel)."
    return "Trained: draw a path on the drawing pad (Execute panel) and press *Execute* under it."


def view_forward(status: StatusJSON) -> list[float] | None:
    """The camera direction (world) of the tab that teaches, else of the newest tab; None if no
    tab shows its camera (direction words then face the start view)."""
    cams = status.get("cameras") or {}
    teacher = status["teaching"].get("teacher") if status["teaching"] else None
    cam = cams.get(str(teacher)) if teacher is not None else None
    if cam is None and cams:
        cam = cams[max(cams, key=int)]
    if cam is None:
        return None
    return [b - a for a, b in zip(cam["position"], cam["look_at"], strict=True)]


def hand_words(t: dict[str, Any], forward: list[float] | None) -> str:
    """Where the hand is against the nearest area's box, in words: "in the left area's box
    (4 cm from its centre)", or "12 cm too far away — pull it toward you, to get into the left
    area's box" (to the centimetre, facing the teaching tab's camera)."""
    area = t["area"]
    if t["inside"]:
        off = math.dist(t.get("to_centre", (0, 0, 0)), (0, 0, 0))
        return f"in the **{area}** area's box ({max(1, round(100 * off))} cm from its centre)"
    how = move_words(t.get("to_box", (0, 0, 0)), forward) or "at the edge — move it in a little"
    return f"{how}, to get into the **{area}** area's box"


class TeachPanel:
    def __init__(self, server: viser.ViserServer, app: TeachingApp, view: SceneView) -> None:
        self.app = app
        gui = server.gui
        self._guide_on = True
        with gui.add_folder("Teach"):
            self.guide = gui.add_markdown("")
            self.hide_guide = gui.add_button("Got it — hide the guide")
            self.scene = gui.add_dropdown("Scene", app.scene_names(), initial_value=app.scene_name)
            self.scene_text = gui.add_markdown("")
            self.status = gui.add_markdown("…")
            # *Bring the hand to …*: one button per training area of the scene (at most three).
            self.bring = [
                gui.add_button(f"Bring the hand to the {n} area", hint=BRING_HINT, visible=False) for n in BRING_SLOTS
            ]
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
        self._areas: tuple[str, ...] = ()  # the scene's training areas, in the bring buttons' order
        self._pending_scene: str | None = None  # chosen in the dropdown, waiting for the dialog
        self._pending_at = 0.0  # monotonic time the dialog opened (a dialog left open lets go after PENDING_S)
        self._sliders_at = 0.0  # monotonic time the sliders last followed the arm

        @self.scene.on_update
        def _(event) -> None:
            chosen = self.scene.value  # captured now: refresh() puts the dropdown back while the dialog is open
            if event.client is None or chosen == app.scene_name:
                return
            self._pending_scene, self._pending_at = chosen, time.monotonic()
            self._confirm(
                event,
                "Switch scene?",
                f"Switching to scene {chosen} starts afresh. The current session ({app.scene_name}) is kept, and "
                "*Back to the previous session* brings it back.",
                "Switch",
                lambda: self._switch(chosen),
                on_cancel=self._cancel_switch,
                success=f"Scene {chosen}",
            )

        self.hide_guide.on_click(lambda e: self._hide_guide())
        for k, button in enumerate(self.bring):
            self._wire_bring(k, button)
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

    def _wire_bring(self, k: int, button: Any) -> None:
        app = self.app

        @button.on_click
        def _(event) -> None:
            areas = self._areas
            if k < len(areas):
                run_command(event, lambda: app.bring_hand(int(event.client_id or 0), areas[k]))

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

    def _show_scene(self, status: StatusJSON) -> None:
        """The scene's name, description and obstacles, in words (what the 3D view shows)."""
        t = status["teaching"]
        obstacles = ", ".join(t.get("scene_obstacles", [])) or "none"
        text = f"**Scene {status['scene']}:** {t.get('scene_description', '')} · obstacles: {obstacles}"
        if text != self.scene_text.content:
            self.scene_text.content = text

    def _show_bring(self, status: StatusJSON) -> None:
        """One *Bring the hand to …* button per training area; not while recording or executing."""
        areas = tuple(status["teaching"].get("scene_areas", ()))[: len(self.bring)]
        self._areas = areas
        usable = status["mode"] not in ("impedance", "executing")
        done = {a["name"] for a in status["areas"]}
        for k, button in enumerate(self.bring):
            show = k < len(areas) and usable
            if button.visible != show:
                button.visible = show
            if k < len(areas):
                label = f"Bring the hand to the {areas[k]} area" + (" (taught ✓)" if areas[k] in done else "")
                if button.label != label:
                    button.label = label

    def _switch(self, name: str) -> None:
        try:
            self.app.switch_scene(name)
        finally:
            self._pending_scene = None

    def _cancel_switch(self) -> None:
        self._pending_scene = None
        self.scene.value = self.app.scene_name  # type: ignore[misc]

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
        if self._pending_scene is not None and time.monotonic() - self._pending_at > PENDING_S:
            self._pending_scene = None  # the dialog's tab went away without answering
        if self._pending_scene is None and self.scene.value != status["scene"]:
            self.scene.value = status["scene"]  # type: ignore[misc]  # settable at run time (viser 1.1 types say read-only)
        t = status["teaching"]
        mode = status["mode"]
        forward = view_forward(status)
        self.app.face_view(forward)
        self._show_scene(status)
        self._show_bring(status)
        lines = [f"**Now:** {STATE_TEXT.get(mode, '')}"]
        if t:
            mark = "✓" if t["ok"] else "✗"
            posture = f"**{mark} {t['constraint']}**" + ("" if t["ok"] else f" — {'; '.join(t['problems'])}")
            lines.append(f"**Hand:** {hand_words(t, forward)} · posture {posture}")
            # Always the same lines (a line that comes and goes would shift the panels below).
            why = t["why_not_recording"]
            if mode == "holding" and why and why.startswith("move the arm into the posture"):
                why = None  # the plain "held still" needs no reason line
            lines.append(
                f"**Not recording:** {why}" if why else "**Recording rule:** let go in an area's box and keep still"
            )
        if mode == "impedance":
            n = status["sample_count"]
            pct = f" · {min(100.0, 100.0 * t['meets'] / n):.0f} % meet the posture" if t and n else ""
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
