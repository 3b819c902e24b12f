"""Train panel: start the background worker, progress bar, live MSE plot, cancel."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import viser
import viser.uplot as uplot

from ..status import StatusJSON
from ..wording import counted
from . import run_command

if TYPE_CHECKING:
    from ..scene_view import SceneView
    from ..teaching_app import TeachingApp

PLOT_EVERY_S = 1.0


class TrainPanel:
    def __init__(self, server: viser.ViserServer, app: TeachingApp, view: SceneView) -> None:
        self.app = app
        self.server = server
        gui = server.gui
        with gui.add_folder("Train"):
            self.start = gui.add_button("Train network")
            self.cancel = gui.add_button("Cancel training", color="red", disabled=True)
            self.progress = gui.add_progress_bar(0.0, animated=False)
            self.text = gui.add_markdown("Not trained yet.")
            self.plot = gui.add_uplot(
                data=(np.zeros(1), np.zeros(1)),
                series=(uplot.Series(label="epoch"), uplot.Series(label="MSE (normalised)", stroke="#e74c3c", width=2)),
                scales={"x": uplot.Scale(time=False, auto=True), "y": uplot.Scale(auto=True)},
                title="MSE per epoch",
                aspect=1.6,
                visible=False,  # no axes without data: shown with the first epoch
            )
        self.start.on_click(lambda e: run_command(e, app.start_training))
        self.cancel.on_click(lambda e: run_command(e, app.cancel_training))
        self._n: tuple | None = None
        self._plot_t = 0.0
        self._text: str | None = None

    def refresh(self, status: StatusJSON) -> None:
        t = status["training"]
        running = t["state"] == "running"
        self.cancel.disabled = not running
        self.start.disabled = running
        if self.progress.animated != running:  # something moves while the first epoch runs
            self.progress.animated = running
        # The plot carries the whole history: at most PLOT_EVERY_S while training runs.
        key = (t["epoch"], t["state"])
        if key != self._n and (not running or time.monotonic() - self._plot_t >= PLOT_EVERY_S):
            hist = self.app.training_history()
            self._n = key
            self._plot_t = time.monotonic()
            if hist:
                self.plot.data = (np.arange(1, len(hist) + 1, dtype=float), np.asarray(hist, float))
            self.plot.visible = len(hist) > 1  # one point draws no line: the text says it
            self.progress.value = 100.0 * t["epoch"] / t["max_epochs"] if t["max_epochs"] else 0.0  # type: ignore[misc]
        if t["state"] == "done":
            self.progress.value = 100.0  # type: ignore[misc]
        if running:
            mse = "–" if t["mse"] is None else f"{t['mse']:.3f}"
            text = f"**Training** on {counted(t['samples'], 'sample')}: epoch {t['epoch']}/{t['max_epochs'] or '…'}, MSE {mse}"
            if t.get("budget_s"):
                text += f", {t.get('elapsed_s') or 0.0:.0f} s of the {t['budget_s']:g} s budget"
        elif t["message"]:
            text = t["message"]
        else:
            text = "**Trained network loaded.**" if status["trained"] else "Not trained yet."
        if text != self._text:
            self._text = text
            self.text.content = text
