"""The panel's plan of one measuring surface: the PNGs' plan (room coordinates, luminaire symbols, colour scale of
the surface's own range: :func:`kido_warp.evaluation.plots.surface_pixels`) drawn into an image so that it never
holds up the relight and publish loop.

A plan takes a few hundred milliseconds of matplotlib, far longer than the first update after a move, and in a
thread it would hold the interpreter's lock meanwhile. So it is drawn in a process of its own at a lower CPU
priority (:class:`PlanProcess`: the surface's evaluation and the luminaires go there, the image comes back), and only
once the layout has rested ``SETTLE_S`` (a drag in progress is not redrawn), at most once every ``REFRESH_S``
while the simulation refines, and at once when another surface is chosen. The luminaire symbols are those of the
state drawn: they follow every move once it rests.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from multiprocessing.connection import Connection
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from kido_warp.evaluation.evaluation import SurfaceEvaluation
from kido_warp.evaluation.labels import surface_labels
from kido_warp.evaluation.plots import surface_pixels
from kido_warp.scene.model import Scene

if TYPE_CHECKING:  # not at run time: the drawing process imports this module and needs no more
    from kido_warp.view.session import LuminairePose, ViewState

Draw = Callable[[SurfaceEvaluation, Scene, str], NDArray[np.uint8]]
"""Draws a surface's plan with the luminaires of a scene and a label into an RGB image (:func:`plan_image`)."""

DPI = 80
"""Resolution of the panel's plan [dots per inch]: the PNG's 7.5 in page is 600 px wide."""
SETTLE_S = 1.0
"""The plan of a new layout is drawn once no edit has come for this long [s]."""
REFRESH_S = 2.0
"""Least time between two plans of the same layout as it refines [s]."""
STOP_S = 1.0
"""How long the drawing process is given to end after the view stops [s]."""
NICENESS = 10
"""The drawing process's niceness increment (POSIX): on a busy CPU it yields to the simulation and the server."""


def plan_image(s: SurfaceEvaluation, scene: Scene | None, *, label: str | None = None,
               dpi: float = DPI) -> NDArray[np.uint8]:
    """The plan page of surface ``s`` (luminaires of ``scene``; None: none) as an RGB image [H, W, 3]."""
    return surface_pixels(s, scene, label=label, dpi=dpi)[..., :3].copy()


def posed(scene: Scene, poses: Sequence[LuminairePose]) -> Scene:
    """The luminaires of ``scene`` at ``poses`` in a scene of their own (no geometry, no surfaces): what the plan's
    symbols need, and little to send to the drawing process."""
    lums = [replace(lum, position=np.array(p.position), rotation=np.array(p.rotation), dimming=p.dimming)
            for lum, p in zip(scene.luminaires, poses, strict=True)]
    return Scene(np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3)), luminaires=lums, task=scene.task,
                 source=scene.source)


class PlanProcess:
    """:func:`plan_image` in a process of its own (started at once; it ends when this end of its pipe closes, also
    when the viewer's process ends without stopping it)."""

    def __init__(self) -> None:
        context = multiprocessing.get_context("spawn")  # no fork of a process with threads and Warp in it
        self._pipe, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child,), name="kido-view-plans", daemon=True)
        self._process.start()
        child.close()

    def __call__(self, s: SurfaceEvaluation, scene: Scene, label: str) -> NDArray[np.uint8]:
        """The plan image, drawn in the process (raises what it raised there)."""
        self._pipe.send((s, scene, label))
        done, value = self._pipe.recv()
        if not done:
            raise value
        return value

    def stop(self) -> None:
        """Close the pipe; the process ends (waited for ``STOP_S``, then ended)."""
        self._pipe.close()
        self._process.join(STOP_S)
        if self._process.is_alive():
            self._process.terminate()


def _serve(pipe: Connection) -> None:
    """The drawing process: a plan for every request until the pipe closes."""
    if hasattr(os, "nice"):
        os.nice(NICENESS)
    while True:
        try:
            s, scene, label = pipe.recv()
        except (EOFError, OSError):
            return
        try:
            pipe.send((True, plan_image(s, scene, label=label)))
        except Exception as error:  # handed back to the viewer
            pipe.send((False, error))


class PlanView:
    """A surface menu and the chosen surface's plan in a viser GUI, kept up to date by a thread of its own.

    Args:
        gui: The viser GUI (``server.gui``), inside the folder the controls go to.
        scene: The session's scene (its surfaces, in evaluation order; its luminaires for the symbols).
        draw: What draws a plan (None: a :class:`PlanProcess`, stopped with the view).
    """

    def __init__(self, gui: Any, scene: Scene, draw: Draw | None = None) -> None:
        self._scene = scene
        self._draw: Draw = draw if draw is not None else PlanProcess()
        self._labels = surface_labels(scene.surfaces)
        self.menu = gui.add_dropdown("Plan of", self._labels, initial_value=self._labels[0],
                                     hint="The surface whose plan is drawn below (room coordinates, as the PNGs)")
        self.image = gui.add_image(np.full((8, 8, 3), 255, np.uint8), label=None, format="png",
                                   visible=False)  # until the first plan
        self.note = gui.add_markdown("")
        self.drawn: tuple[int, str] | None = None
        """(state version, surface label) of the plan on screen; None before the first."""
        self.draw_s = 0.0
        """Duration of the last plan's drawing [s]."""
        self._drawn_at, self._drawn_layout = -np.inf, -1
        self._cond = threading.Condition()
        self._state: ViewState | None = None
        self._layout_at = time.monotonic()
        self._stopping = False
        self.menu.on_update(lambda _: self._wake())
        self._thread = threading.Thread(target=self._loop, name="kido-view-plan", daemon=True)
        self._thread.start()

    def show(self, state: ViewState) -> None:
        """Hand over a published state (returns at once; the plan follows as the module docstring says)."""
        with self._cond:
            if self._state is None or state.layout != self._state.layout:
                self._layout_at = time.monotonic()
            self._state = state
            self._cond.notify_all()

    def stop(self) -> None:
        """Stop the drawing thread (after the plan in progress)."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        self._thread.join()
        if isinstance(self._draw, PlanProcess):
            self._draw.stop()

    def _wake(self) -> None:
        with self._cond:
            self._cond.notify_all()

    def _due(self) -> float | None:
        """Seconds until the newest state's plan is due (0: now), None when nothing is to be drawn (lock held)."""
        state = self._state
        if state is None or state.evaluation is None:
            return None
        label = self.menu.value
        if self.drawn is not None and self.drawn[0] >= state.version and self.drawn[1] == label:
            return None
        if self.drawn is not None and self.drawn[1] != label:
            return 0.0  # another surface chosen: at once
        now = time.monotonic()
        settle = self._layout_at + SETTLE_S - now
        refresh = self._drawn_at + REFRESH_S - now if self._drawn_layout == state.layout else 0.0
        return max(settle, refresh, 0.0)

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._stopping:
                    due = self._due()
                    if due == 0.0:
                        break
                    self._cond.wait(due if due is not None else None)
                if self._stopping:
                    return
                state, label = self._state, self.menu.value
            assert state is not None and state.evaluation is not None
            index = self._labels.index(label)
            start = time.perf_counter()
            try:
                image = self._draw(state.evaluation.surfaces[index], posed(self._scene, state.poses), label)
            except ValueError as error:  # a surface without the frame a plan is drawn from
                self.note.content, self.image.visible = f"No plan: {error}", False
            except (EOFError, OSError):  # the drawing process ended (the view stops)
                return
            else:
                self.image.image, self.image.visible, self.note.content = image, True, ""
            self.draw_s = time.perf_counter() - start
            with self._cond:
                self.drawn, self._drawn_at, self._drawn_layout = (state.version, label), time.monotonic(), state.layout
