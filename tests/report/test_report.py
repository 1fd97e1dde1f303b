"""The planner's report: the bundled office's PDF (text and page 1 rendered), ``kido report`` of the same folder,
bad input, and the room plan's geometry against analytic answers."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pypdfium2
import pytest
from conftest import run_kido as kido
from PIL import Image

import kido_warp
from kido_warp.evaluation.labels import observer_label, surface_labels
from kido_warp.evaluation.plots import DPI
from kido_warp.jobs import SimulateOptions, simulate_scene
from kido_warp.report import REPORT_FILE, read_run
from kido_warp.report.plan import CUT_HEIGHT_M, furniture, section
from kido_warp.report.tables import compliance_rows
from kido_warp.scene.builder import SceneBuilder
from kido_warp.scene.model import Scene
from kido_warp.scenes import scene_path

OFFICE_RUN = SimulateOptions(samples=4, bounces=1, resolution=(8, 8), report=True)
"""The office, cheaply: one bounce (the observers need indirect light for a UGR), 4 samples, 8 × 8 grids."""


def pdf_text(path: Path) -> list[str]:
    """The text of every page, whitespace runs as single spaces."""
    document = pypdfium2.PdfDocument(path)
    try:
        return [" ".join(document[i].get_textpage().get_text_range().split()) for i in range(len(document))]
    finally:
        document.close()


@pytest.fixture(scope="module")
def office(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An office run with --report: its output folder."""
    out = tmp_path_factory.mktemp("office") / "out"
    run = simulate_scene(scene_path("office"), out, OFFICE_RUN)
    assert out / REPORT_FILE in run.written and run.written[-1].name == "results.json"
    return out


@pytest.fixture(scope="module")
def document(office: Path) -> dict:
    return json.loads((office / "results.json").read_text())


def test_the_report_names_every_surface_verdict_ugr_and_the_schedule(office: Path, document: dict) -> None:
    pages = pdf_text(office / REPORT_FILE)
    text = " ".join(pages)
    scene = kido_warp.load_scene(scene_path("office"))
    labels = surface_labels(scene.surfaces)
    assert len(labels) == len(document["surfaces"]) >= 13  # 13 in the scene, and the derived bands if any
    for label, entry in zip(labels, document["surfaces"], strict=True):
        assert label in text
        page = next(p for p in pages if f"{label}: {entry['verdict']}" in p)  # its own page, title and verdict
        assert f"{entry['E_avg']:.1f}" in page
    assert f"Overall verdict: {document['verdict'].upper()}" in pages[0]
    assert kido_warp.__version__ in pages[0] and "34.2" in pages[0]
    assert "Room: 6.00 m (x) × 5.00 m (z), height 3.00 m, floor 30.0 m²" in pages[0]  # the office's 6 × 5 × 3 m
    compliance = " ".join(p for p in pages if "Compliance" in p)
    assert len(document["glare"]) == 4
    for g in document["glare"]:
        assert g["UGR"] is not None
        assert f"{observer_label(g['name'])} UGR {g['UGR']:.1f} ±" in compliance
        assert f"≤ {g['UGR_L']:g} {g['verdict']}" in compliance
    schedule = next(p for p in pages if "Luminaire schedule" in p)
    assert "ICEAL8-2X150-FL-CG1" in schedule and "comet.ies" in schedule
    assert "comet1, comet2, comet3" in schedule and " 3 " in schedule
    assert f"Installed power {document['energy']['installed_W']:.0f} W" in schedule
    for words in ("Room plan", "comet1", "Observer 1", "West wall", "1 m"):
        assert words in pages[1]


def test_the_compliance_table_has_every_check_of_results_json(office: Path, document: dict) -> None:
    rows = compliance_rows(read_run(office, kido_warp.__version__))
    checks = sum(max(len(s["checks"]), 1) for s in document["surfaces"])
    assert len(document["colour_rendering"]) == 1  # one product (comet.ies) against 34.2's R_a ≥ 80
    assert len(rows) == checks + len(document["glare"]) + 1
    informative = [r for r in rows if r.cells[-1].endswith("(informative)")]
    assert {r.cells[1] for r in informative} == {"Ē_m,m"}
    assert all(r.verdict is None for r in informative)
    rendering = next(r for r in rows if r.cells[1] == "R_a")  # the IES file states no R_a: unknown, not a guess
    assert rendering.cells == ("comet.ies (3×)", "R_a", "not stated", "≥ 80", "unknown") and rendering.verdict is None


def test_page_one_is_not_blank(office: Path) -> None:
    document = pypdfium2.PdfDocument(office / REPORT_FILE)
    image = np.asarray(document[0].render(scale=1).to_pil().convert("RGB"), dtype=np.int32)
    document.close()
    assert image.shape[0] > image.shape[1] > 500  # A4 portrait at 72 dpi: 842 × 595
    ink = np.any(image < 200, axis=2).mean()
    assert 0.005 < ink < 0.5
    red = (image[:, :, 0] > 150) & (image[:, :, 1] < 80) & (image[:, :, 2] < 80)  # the verdict "FAIL" in red
    assert red.sum() > 100


def test_a_surface_page_prints_the_plan_of_its_png_at_its_own_size(office: Path, document: dict) -> None:
    report = pypdfium2.PdfDocument(office / REPORT_FILE)
    try:
        page = report[3]  # cover, room plan, schedule, then the first surface
        images = [o for o in page.get_objects() if o.type == pypdfium2.raw.FPDF_PAGEOBJ_IMAGE]
        assert len(images) == 1
        picture = np.asarray(images[0].get_bitmap(render=False).to_pil().convert("RGB"))
        left, _, right, _ = images[0].get_bounds()
    finally:
        report.close()
    with Image.open(office / document["surfaces"][0]["png"]) as png:
        plan = np.asarray(png.convert("RGB"))
    np.testing.assert_array_equal(picture, plan[len(plan) - len(picture):])  # the PNG's pixels below its title
    assert right - left == pytest.approx(plan.shape[1] / DPI * 72, abs=0.01)  # printed 1:1 [pt]


def test_kido_report_renders_the_same_report_from_the_folder(office: Path, tmp_path: Path, monkeypatch,
                                                             capsys) -> None:
    copy = tmp_path / "run"
    shutil.copytree(office, copy)
    (copy / REPORT_FILE).unlink()
    status, out, err = kido(monkeypatch, capsys, "report", copy)
    assert (status, err) == (0, "")
    assert str(copy / REPORT_FILE) in out
    assert pdf_text(copy / REPORT_FILE) == pdf_text(office / REPORT_FILE)


def _broken(office: Path, tmp_path: Path, change) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(office, copy)
    (copy / REPORT_FILE).unlink()
    document = json.loads((copy / "results.json").read_text())
    change(document, tmp_path)
    (copy / "results.json").write_text(json.dumps(document))
    return copy


def _other_scene(document: dict, tmp_path: Path) -> None:
    scene = SceneBuilder(task="34.2").add_room((3.0, 2.5, 2.0), floor=0.2, walls=0.5, ceiling=0.7)
    scene.add_point_light("lamp", (1.5, 2.3, 1.0), 800.0)
    scene.add_rect_grid("kido_rect_workspace_desk1", (0.5, 0.75, 1.5), (2.5, 0.75, 1.5), (0.5, 0.75, 0.5), (8, 8))
    from kido_warp.scene.export import save_gltf

    save_gltf(scene.build(), tmp_path / "other.gltf")
    document["scene"] = str(tmp_path / "other.gltf")


def _moved_grid(document: dict, tmp_path: Path) -> None:
    moved = tmp_path / "office"
    shutil.copytree(Path(document["scene"]).parent, moved)
    gltf = json.loads((moved / "office.gltf").read_text())
    node = next(n for n in gltf["nodes"] if n.get("name") == "kido_rect_workspace_desk1")
    node["translation"][0] += 0.1
    (moved / "office.gltf").write_text(json.dumps(gltf))
    document["scene"] = str(moved / "office.gltf")


@pytest.mark.parametrize(("change", "message"), [
    (lambda d, _: d["settings"].update(kido_version="0.0.1"), "written by kido 0.0.1"),
    (lambda d, _: d["settings"].pop("kido_version"), "written by another kido version"),
    (lambda d, t: d.update(scene=str(t / "gone.gltf")), "is missing (moved or deleted?)"),
    (_other_scene, "the scene has changed since the run"),
    (_moved_grid, "kido_rect_workspace_desk1 has moved"),
    (lambda d, _: d.pop("surfaces"), "malformed (KeyError"),
    (lambda d, _: d["surfaces"][0].update(E_avg=d["surfaces"][0]["E_avg"] * 1.01), "does not average to"),
])
def test_bad_results_folders_are_one_line_and_write_nothing(office: Path, tmp_path: Path, monkeypatch, capsys,
                                                            change, message: str) -> None:
    copy = _broken(office, tmp_path, change)
    status, out, err = kido(monkeypatch, capsys, "report", copy)
    assert status == 2 and out == ""
    assert message in err and err.count("\n") == 1
    assert not (copy / REPORT_FILE).exists()


def test_a_folder_without_results_is_refused(tmp_path: Path, monkeypatch, capsys) -> None:
    status, _, err = kido(monkeypatch, capsys, "report", tmp_path)
    assert status == 2 and "not a kido results folder" in err and err.count("\n") == 1


def _room_with_desk() -> Scene:
    return (SceneBuilder().add_room((4.0, 3.0, 5.0), floor=0.2, walls=0.5, ceiling=0.7)
            .add_box((1.0, 0.0, 1.0), (2.0, 0.75, 1.5), 0.5, name="desk").build())


def test_the_section_of_a_room_is_its_perimeter_and_a_low_desk_is_not_cut() -> None:
    scene = _room_with_desk()
    segments = section(scene, CUT_HEIGHT_M)
    lengths = np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1)
    np.testing.assert_allclose(lengths.sum(), 2 * (4.0 + 5.0), rtol=1e-12)
    assert np.all(np.isin(np.round(segments[..., 0], 9), [0.0, 4.0]) | np.isin(np.round(segments[..., 1], 9),
                                                                              [0.0, 5.0]))
    desk = section(scene, 0.5)  # through the desk too: the room's perimeter plus the desk's
    np.testing.assert_allclose(np.linalg.norm(desk[:, 1] - desk[:, 0], axis=1).sum(), 18.0 + 2 * (1.0 + 0.5))


def test_furniture_is_the_desk_top_and_its_sides_not_the_floor_or_ceiling() -> None:
    tops, sides = furniture(_room_with_desk())
    a, b = tops[:, 1] - tops[:, 0], tops[:, 2] - tops[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    np.testing.assert_allclose(area.sum(), 1.0 * 0.5)  # the desk's top (its bottom lies on the floor)
    assert tops[..., 0].min() == 1.0 and tops[..., 0].max() == 2.0
    assert len(sides) > 0 and sides[..., 1].min() >= 0.0  # the room's walls and the desk's sides, edge-on


def test_bands_around_task_areas_are_drawn_as_their_cells() -> None:
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    from kido_warp.report.plan import cell_quads, draw_surfaces
    from kido_warp.scene.surroundings import add_surroundings

    scene = add_surroundings(kido_warp.load_scene(scene_path("office")))
    bands = [s for s in scene.surfaces if s.cells is not None]
    assert bands
    ax = Figure().add_subplot()
    draw_surfaces(ax, scene.surfaces, surface_labels(scene.surfaces), [None] * len(scene.surfaces))
    tinted = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert [len(c.get_paths()) for c in tinted] == [len(s.cells) for s in bands]
    for band in bands:  # each cell's centre is the band's measuring point (top view)
        np.testing.assert_allclose(cell_quads(band).mean(axis=1), band.points[:, [0, 2]], atol=1e-9)


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from kido_warp.scene.export import save_gltf

    builder = SceneBuilder(task="34.2").add_room((3.0, 2.5, 2.0), floor=0.2, walls=0.5, ceiling=0.7)
    builder.add_point_light("lamp", (1.5, 2.3, 1.0), 800.0)
    builder.add_rect_grid("kido_rect_workspace_desk", (0.5, 0.75, 1.5), (2.5, 0.75, 1.5), (0.5, 0.75, 0.5), (4, 2))
    path = tmp_path_factory.mktemp("small") / "small.gltf"
    save_gltf(builder.build(), path)
    return path


def test_kido_simulate_report_writes_the_pdf_in_the_output_set(small: Path, tmp_path: Path, monkeypatch,
                                                                capsys) -> None:
    status, out, err = kido(monkeypatch, capsys, "simulate", small, "--bounces", "0", "--samples", "1", "--report",
                            "--out", tmp_path / "out")
    assert status == 0, err
    text = " ".join(pdf_text(tmp_path / "out" / REPORT_FILE))
    assert "Desk" in text and "Luminaire schedule" in text and "lamp" in text


def test_a_report_that_fails_leaves_the_output_folder_as_it_was(small: Path, tmp_path: Path, monkeypatch) -> None:
    import kido_warp.report

    def broken(*_: object, **__: object) -> bytes:
        raise KeyboardInterrupt  # Ctrl-C while the report is drawn

    monkeypatch.setattr(kido_warp.report, "report_pdf", broken)
    with pytest.raises(KeyboardInterrupt):
        simulate_scene(small, tmp_path / "out", SimulateOptions(samples=1, bounces=0, report=True))
    assert not (tmp_path / "out").exists()
