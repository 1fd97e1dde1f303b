"""The browser front end: the port check, the server, what it shows, and a headless Chromium loading the page."""

from __future__ import annotations

import socket
import time
import types
import urllib.request

import numpy as np
import pytest
from browser import Chromium, needs_chromium
from viewtools import BOUNCES, office

from kido_warp.errors import KidoError
from kido_warp.evaluation.requirements import builtin_requirements
from kido_warp.view.app import HOST, ViewApp, check_port, free_port
from kido_warp.view.meshes import reflectance_srgb
from kido_warp.view.session import Session
from kido_warp.view.textures import rect_image, surface_colors

WAIT_S = 60.0
WINDOW = (1280, 800)
CANVAS = (slice(150, 650), slice(320, 940))
"""Screenshot rows and columns around the room: right of the browser's notice, left of the control panel."""
OFFICE = office()
"""The office at the tests' grid."""


def serve(session: Session, attempts: int = 5) -> ViewApp:
    """A ViewApp of ``session`` on a free port, another one when the port was taken between the probe and the bind
    (CI saw it: the Ray workers of the batch tests beside these take ports at random)."""
    for _ in range(attempts - 1):
        try:
            return ViewApp(session, port=free_port())
        except KidoError as error:
            if "is in use" not in str(error):
                raise
    return ViewApp(session, port=free_port())


@pytest.fixture(scope="module")
def served():
    session = Session(OFFICE, bounces=BOUNCES, device="cpu", max_samples=16).start()
    app = serve(session)
    yield session, app
    app.stop()
    session.stop()


def shown(app: ViewApp, session: Session, predicate) -> object:
    """Wait for a session state matching ``predicate`` and for the app to have drawn it."""
    state = session.wait(predicate, WAIT_S)
    deadline = time.monotonic() + WAIT_S
    while app.shown_version < state.version:
        assert time.monotonic() < deadline, "the app did not draw the state"
        time.sleep(0.02)
    return state


def test_check_port_refuses_a_port_in_use() -> None:
    with socket.socket() as taken:
        taken.bind((HOST, 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(KidoError, match=f"port {port} on 127.0.0.1 is in use"):
            check_port(port)
    check_port(free_port())
    with pytest.raises(KidoError, match="within 1..65535"):
        check_port(70000)


def test_server_serves_the_client_and_draws_the_state(served) -> None:
    session, app = served
    with urllib.request.urlopen(app.url, timeout=10) as page:
        assert page.status == 200 and b"<html" in page.read(2000).lower()
    state = shown(app, session, lambda st: st.status == "converged")
    for s in state.evaluation.surfaces:
        handle = app._surfaces[s.surface.name]
        expected = surface_colors(s)
        if s.surface.shape == "rect":
            assert np.array_equal(handle.image, rect_image(s.surface, expected)), s.surface.name
        else:
            assert np.array_equal(handle.colors, expected), s.surface.name
    assert app.panel.room.content.startswith(f"**Room: {state.evaluation.verdict}")
    layout = session.move_luminaire(2, position=[4.0, 2.6, -3.0])  # as the API or the optimiser would
    shown(app, session, lambda st: st.layout == layout)
    assert np.allclose(app._gizmos[2].position, [4.0, 2.6, -3.0])
    layout = session.set_reflectance("room_floor", [0.8, 0.1, 0.1])
    shown(app, session, lambda st: st.layout == layout)
    floor = [h for h in app._geometry if h.name.endswith("_room_floor")]
    assert len(floor) == 1 and tuple(floor[0].color) == tuple(reflectance_srgb(np.array([0.8, 0.1, 0.1])))
    session.set_reflectance("room_floor", OFFICE.reflectance[OFFICE.triangle_node.index("room_floor")])
    with pytest.raises(KidoError, match="is in use"):
        ViewApp(session, port=app.server.get_port())


def blank_fraction(image: np.ndarray) -> float:
    """Share of canvas pixels that are (nearly) the white background."""
    return float(np.mean(np.all(image[CANVAS] >= 235, axis=-1)))


def false_colour_fraction(image: np.ndarray, channel: int) -> float:
    """Share of canvas pixels that are strongly coloured with ``channel`` dominant (0 red, 1 green, 2 blue)."""
    canvas = image[CANVAS]
    others = [c for c in range(3) if c != channel]
    return float(np.mean((canvas[..., channel] - canvas[..., others].max(axis=-1)) > 60))


@needs_chromium
def test_a_browser_shows_the_scene_and_a_reload_the_current_state(served) -> None:
    session, app = served
    shown(app, session, lambda st: st.status == "converged")
    with Chromium(WINDOW) as browser:
        browser.open(app.url)
        # The room drawn (a good part not background) in false colours: red below a requirement, blue above:
        first = browser.screenshot(lambda px: blank_fraction(px) < 0.7 and false_colour_fraction(px, 0) > 0.005
                                   and false_colour_fraction(px, 2) > 0.001)
        for index in range(3):
            session.set_dimming(index, 0.05)  # far too dark: every surface turns red
        shown(app, session, lambda st: st.status == "converged" and st.poses[2].dimming == 0.05)
        browser.open(app.url)  # a reload is a new client: it must get the current state
        red = 2 * false_colour_fraction(first, 0) + 0.01
        second = browser.screenshot(lambda px: false_colour_fraction(px, 0) > red)
    assert false_colour_fraction(second, 2) < false_colour_fraction(first, 2)  # blue (above requirements): gone


class _Client:
    """Stands in for a browser client: records notifications."""

    def __init__(self) -> None:
        self.notes: list[tuple[str, str]] = []

    def add_notification(self, title: str, body: str, **_: object) -> None:
        self.notes.append((title, body))


def test_optimise_animates_the_layout_and_ends_in_its_result(monkeypatch) -> None:
    from kido_warp.optimize.params import Layout

    calls = []

    def optimise(scene, task, *, device, requirements, verify, progress):
        calls.append((task, device, verify, sorted(requirements)))
        lums = scene.luminaires
        start = Layout(np.array([l.position for l in lums]), np.array([l.rotation for l in lums]),
                       np.array([l.dimming for l in lums]))
        for step in range(1, 4):
            moved = Layout(start.position + [0.0, 0.0, -0.3 * step], start.rotation, start.dimming)
            progress(types.SimpleNamespace(layout=moved))
        return types.SimpleNamespace(scene=moved.applied_to(scene))

    monkeypatch.setattr("kido_warp.view.app._find_optimiser", lambda: optimise)
    session = Session(OFFICE, bounces=BOUNCES, device="cpu", max_samples=16).start()
    app = serve(session)
    try:
        assert not app.panel.optimise.disabled
        client = _Client()
        app.panel._start_optimiser(types.SimpleNamespace(client=client))
        state = session.wait(lambda st: client.notes and st.poses[0].position[2] == pytest.approx(-1.6 - 0.9)
                             and st.status == "converged", WAIT_S)
    finally:
        app.stop()
        session.stop()
    assert calls == [(None, "cpu", False, sorted(builtin_requirements()))]  # the session's whole task table
    assert client.notes == [("Optimised", "the luminaires are at the optimiser's layout")]
    assert [p.position[2] for p in state.poses] == pytest.approx([-2.5] * 3) and not session.paused


def test_without_an_optimiser_the_button_is_disabled(monkeypatch) -> None:
    monkeypatch.setattr("kido_warp.view.app._find_optimiser", lambda: None)
    session = Session(OFFICE, bounces=BOUNCES, device="cpu")
    app = serve(session)
    try:
        assert app.panel.optimise.disabled and "no optimise()" in app.panel.optimise.hint
    finally:
        app.stop()
