"""The report's pages, each a matplotlib ``Figure`` of A4 portrait size with a fixed layout (no layout engine:
constrained layout alone would take seconds for the office's pages).

Cover, room plan, luminaire schedule, one page per measuring surface, the compliance table (continued over as
many pages as it needs). Text is real text (the PDF is searchable); colours follow the verdicts of
:data:`kido_warp.evaluation.plots.VERDICT_COLORS`.
"""

from __future__ import annotations

import datetime
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.backend_bases import RendererBase
from matplotlib.backends.backend_pdf import Op, PdfFile
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from kido_warp.evaluation.labels import surface_labels
from kido_warp.evaluation.plots import (
    DPI,
    LEFT_IN,
    TITLE_INSET,
    VERDICT_COLORS,
    PlanPicture,
    draw_title_block,
    picture_top_in,
    render_surface,
)
from kido_warp.evaluation.png import RowStream
from kido_warp.report.plan import CUT_HEIGHT_M, draw_observers, draw_room, draw_scale_bar, draw_surfaces
from kido_warp.report.record import RunRecord
from kido_warp.report.tables import (
    COMPLIANCE_COLUMNS,
    SCHEDULE_COLUMNS,
    Row,
    compliance_rows,
    energy_lines,
    requirement_text,
    schedule_rows,
    tasks,
)

A4_IN = (8.27, 11.69)
"""A4 portrait [in]."""
MARGIN = 0.07
"""Left and right page margin [fraction of the width]."""
ROWS_PER_PAGE = 46
"""Compliance-table rows on one page (more continue on the next)."""
CELL_PAD = 0.006
"""Space left of the text in a table cell [fraction of the page width]."""
MAX_WARNINGS = 12
"""Warnings listed on the cover (all are in results.json)."""
ROW_HEIGHT = 0.018
"""Height of one table row [fraction of the page height]."""
CHAR_EM = 0.55
"""Average character width of the page font (DejaVu Sans) [em], for wrapping."""
LINE_SPACING = 1.45
SURFACE_TOP = 0.935
"""Top of a surface page's title block [fraction of the page height]; its plan (at most 7.9 in high) follows."""
VERDICT_WORDS = {"pass": "PASS", "fail": "FAIL", "uncertain": "UNCERTAIN", None: "NO REQUIREMENT"}


def project_name(record: RunRecord) -> str:
    """The project's name: the scene's root extras ``"name"`` (or ``"project"``), else the scene file's stem."""
    extras = record.scene.extras
    given = extras.get("name") or extras.get("project")
    return str(given) if isinstance(given, str) and given.strip() else Path(str(record.document["scene"])).stem


def _page(title: str, record: RunRecord) -> Figure:
    figure = Figure(figsize=A4_IN, dpi=DPI)  # images (the plans' pictures) are resampled to this: theirs, 1:1
    figure.text(MARGIN, 0.965, title, fontsize=15, fontweight="bold", va="top")
    figure.text(1 - MARGIN, 0.965, project_name(record), fontsize=9, ha="right", va="top", color="#555555")
    figure.add_artist(_rule(figure, 0.945))
    return figure


def _rule(figure: Figure, y: float) -> Line2D:
    return Line2D([MARGIN, 1 - MARGIN], [y, y], transform=figure.transFigure, color="#999999", linewidth=0.6)


def paragraph(figure: Figure, y: float, text: str, fontsize: float = 8.5, **style) -> float:
    """Write ``text`` at height ``y`` (fraction of the page, top of the text) between the margins, wrapped to
    the width; returns the height just below it. Lines already in ``text`` are kept."""
    chars = int((1 - 2 * MARGIN) * A4_IN[0] * 72 / (CHAR_EM * fontsize))
    lines = [wrapped for line in text.split("\n") for wrapped in (textwrap.wrap(line, chars, subsequent_indent=" " * (
        len(line) - len(line.lstrip()))) or [""])]
    figure.text(MARGIN, y, "\n".join(lines), fontsize=fontsize, va="top", linespacing=LINE_SPACING, **style)
    return y - len(lines) * fontsize * LINE_SPACING / 72 / A4_IN[1]


def add_footers(pages: Sequence[Figure], record: RunRecord, version: str) -> None:
    """Footer of every page: the software, the scene file and "page i of n"."""
    for number, figure in enumerate(pages, start=1):
        figure.text(MARGIN, 0.025, f"kido_warp {version} · {record.document['scene']}", fontsize=6.5,
                    color="#777777")
        figure.text(1 - MARGIN, 0.025, f"page {number} of {len(pages)}", fontsize=6.5, ha="right", color="#777777")


def _room_summary(record: RunRecord) -> str:
    surfaces = [s["verdict"] for s in record.document["surfaces"]]
    observers = [g["verdict"] for g in record.document.get("glare") or []]
    parts = []
    for what, verdicts in (("surfaces", surfaces), ("observers", observers)):
        required = [v for v in verdicts if v is not None]
        if required:
            counts = ", ".join(f"{required.count(v)} {v}" for v in ("pass", "fail", "uncertain") if v in required)
            parts.append(f"{counts} of {len(required)} required {what}")
    return "; ".join(parts)


def room_text(record: RunRecord) -> str:
    """The room's size: the geometry's bounding box [m] and the floor area results.json gives."""
    if not len(record.scene.vertices):
        return "Room: no geometry"
    lo, hi = record.scene.bounds()
    floor = (record.document.get("energy") or {}).get("floor_m2")
    return (f"Room: {hi[0] - lo[0]:.2f} m (x) × {hi[2] - lo[2]:.2f} m (z), height {hi[1] - lo[1]:.2f} m"
            + (f", floor {floor:.1f} m²" if floor else ""))


def cover_page(record: RunRecord, version: str, today: datetime.date) -> Figure:
    """Project, date, tasks, the overall verdict, the method and the software version."""
    d = record.document
    figure = _page("Lighting report", record)
    figure.text(MARGIN, 0.9, project_name(record), fontsize=22, va="top")
    y = paragraph(figure, 0.85, f"Scene: {d['scene']}\n{room_text(record)}\nDate: {today.isoformat()}", 9) - 0.03
    verdict = d.get("verdict")
    figure.text(MARGIN, y, f"Overall verdict: {VERDICT_WORDS.get(verdict, str(verdict))}", fontsize=18,
                fontweight="bold", color=VERDICT_COLORS.get(verdict, VERDICT_COLORS[None]), va="top")
    y = paragraph(figure, y - 0.035, _room_summary(record) or "No requirement applies (no task reference in the "
                  "scene).", 9) - 0.03
    y = paragraph(figure, y, "Task(s), EN 12464-1:2021", 11, fontweight="bold") - 0.005
    for requirement in tasks(record):
        y = paragraph(figure, y, f"{requirement.ref}  {requirement.label}\n    {requirement_text(requirement)}")
        y -= 0.01
    if not tasks(record):
        y = paragraph(figure, y, "none")
    y = paragraph(figure, y - 0.02, "Method", 11, fontweight="bold") - 0.005
    indirect = (f"up to {d['bounces']} diffuse reflections per path" if d["bounces"] else "direct light only")
    method = (f"Monte Carlo path tracing (kido_warp on NVIDIA Warp, device {d['device']}): {d['samples']} indirect "
              f"samples per point, {indirect}; maintained illuminance (maintenance factors applied).\n"
              f"Error bars are ±{d.get('coverage_k', 2.0):g}σ (≈ 95 %): a verdict is \"uncertain\" when its error "
              "bar straddles the limit.")
    y = paragraph(figure, y, method) - 0.02
    y = paragraph(figure, y, f"Software: kido_warp {version}") - 0.03
    warnings = d.get("warnings") or []
    if warnings:
        y = paragraph(figure, y, "Warnings", 11, fontweight="bold", color=VERDICT_COLORS["uncertain"]) - 0.005
        for line in warnings[:MAX_WARNINGS]:
            y = paragraph(figure, y, f"• {line}", 7.5)
        if len(warnings) > MAX_WARNINGS:
            paragraph(figure, y, f"… and {len(warnings) - MAX_WARNINGS} more in results.json", 7.5)
    return figure


def plan_page(record: RunRecord) -> Figure:
    """The room plan with luminaires, measuring surfaces and observers."""
    figure = _page("Room plan", record)
    scene = record.scene
    width = 1 - 2 * MARGIN - 0.08
    ax = figure.add_axes((MARGIN + 0.06, 0.2, width, 0.72))
    draw_room(ax, scene)
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    height = min(0.72, width * A4_IN[0] / A4_IN[1] * (y1 - y0) / max(x1 - x0, 1e-9))
    ax.set_position((MARGIN + 0.06, 0.92 - height, width, height))
    draw_surfaces(ax, scene.surfaces, surface_labels(scene.surfaces), [s["verdict"] for s in
                                                                      record.document["surfaces"]])
    draw_observers(ax, record.document.get("glare") or [])
    draw_scale_bar(ax)
    ax.grid(True, color="#eeeeee", linewidth=0.5, zorder=0)
    legend = (f"Section at {CUT_HEIGHT_M:g} m above the floor (black), furniture in top view (grey), luminaires ⊗ "
              "with their ids (and aiming where tilted). Measuring surfaces: task areas dashed, walls solid, cylinders "
              "as circles, surrounding and background bands tinted (ceilings not drawn); observers: eye and line of "
              "sight. Colours: the verdict (green pass, red fail, orange uncertain, grey no requirement).")
    paragraph(figure, 0.92 - height - 0.05, legend, 7.5)
    return figure


def table(figure: Figure, top: float, columns: Sequence[str], rows: Sequence[Row], widths: Sequence[float],
          fontsize: float = 7.0) -> float:
    """Draw a table between the margins from height ``top`` down (fractions of the page): the headings in bold,
    a rule under every row, a row as high as its tallest cell (cells may hold several lines), the last column
    coloured by each row's verdict. Plain texts and one set of lines (matplotlib's ``Axes.table`` took twice as
    long for its cell patches). Returns the height just below it."""
    line = fontsize * LINE_SPACING * 1.2 / 72 / A4_IN[1]
    width = 1 - 2 * MARGIN
    lefts = MARGIN + width * (np.concatenate([[0.0], np.cumsum(widths)[:-1]]) / sum(widths)) + CELL_PAD
    y, rules = top, [top]
    for k, cells in enumerate((columns, *(r.cells for r in rows))):
        verdict = rows[k - 1].verdict if k else None
        for n, (x, cell) in enumerate(zip(lefts, cells, strict=True)):
            color = VERDICT_COLORS.get(verdict, "black") if verdict is not None and n == len(cells) - 1 else "black"
            for i, text in enumerate(cell.split("\n")):  # a text per line: baselines on the table's own grid
                figure.text(x, y - (0.95 + i) * line, text, fontsize=fontsize, va="baseline",
                            fontweight="bold" if k == 0 else "normal", color=color)
        y -= line * max(cell.count("\n") + 1 for cell in cells) + 0.2 * line
        rules.append(y)
    figure.add_artist(LineCollection([[(MARGIN, r), (MARGIN + width, r)] for r in rules], colors="#bbbbbb",
                                     linewidths=0.5, transform=figure.transFigure))
    return y


def schedule_page(record: RunRecord) -> Figure:
    """The luminaire schedule and the energy totals."""
    figure = _page("Luminaire schedule", record)
    y = table(figure, 0.93, SCHEDULE_COLUMNS, schedule_rows(record),
              (0.16, 0.2, 0.12, 0.08, 0.06, 0.08, 0.09, 0.08, 0.05, 0.08), 6.5)
    y = paragraph(figure, y - 0.02, "\n".join(energy_lines(record)), 8)
    paragraph(figure, y - 0.01, "Flux and power per luminaire at full output (before dimming and maintenance); MF: "
              "maintenance factor. Product data from the photometric files' keywords.", 7, color="#555555")
    return figure


def compliance_pages(record: RunRecord) -> list[Figure]:
    """The compliance table, :data:`ROWS_PER_PAGE` rows a page, and what its words mean."""
    rows = compliance_rows(record)
    pages, y = [], 0.93
    for start in range(0, max(len(rows), 1), ROWS_PER_PAGE):
        figure = _page("Compliance, EN 12464-1" + (" (continued)" if start else ""), record)
        y = table(figure, 0.93, COMPLIANCE_COLUMNS, rows[start:start + ROWS_PER_PAGE], (0.26, 0.14, 0.24, 0.14, 0.22))
        pages.append(figure)
    note = ("Value ± 2σ: the simulated value and its Monte Carlo error bar. pass: the whole error bar meets the limit; "
            "fail: it misses it wholly; uncertain: it straddles it. Informative checks do not enter the verdict "
            "(Ē_m,m: needed only in special circumstances). R_a is a property of each luminaire product, as its "
            "photometric file states it (unknown where it states none: IES files have no such field), judged "
            "apart from the room's verdict.")
    paragraph(pages[-1], y - 0.02, note, 7, color="#555555")
    return pages


def surface_page(record: RunRecord, index: int, label: str, plan: PlanPicture | None = None) -> Figure:
    """One measuring surface below the page header: its title block (statistics and checks, as text) over the
    picture of its plan, the plan page of its PNG (:func:`kido_warp.evaluation.plots.render_surface`: drawn once
    for both), printed at its own size (1:1) at :data:`kido_warp.evaluation.plots.DPI`.

    Args:
        record: The run.
        index: Which surface.
        label: Its name.
        plan: Its plan as the PNG outputs drew it (None: drawn here, for the report alone).
    """
    count = len(record.evaluation.surfaces)
    figure = _page(f"Measuring surface {index + 1} of {count}", record)
    s = record.evaluation.surfaces[index]
    if plan is None or plan.picture is None:
        plan = render_surface(s, record.scene, label=label, png=False)
    left, top = MARGIN * A4_IN[0], SURFACE_TOP * A4_IN[1]  # [in]
    draw_title_block(figure, s, label, left, top)
    height = plan.picture_in[1]
    figure.set_dpi(plan.dpi)
    figure.add_artist(Picture(plan.picture, (left - TITLE_INSET * LEFT_IN, top - picture_top_in(s) - height)))
    return figure


class Picture(Artist):
    """A picture (:class:`kido_warp.evaluation.png.RowStream`) with its lower left corner at ``corner`` [in], one
    pixel per dot of the figure's resolution. In a PDF its compressed rows are written as they are, as an inline
    image of the page (PNG predictors, as a PNG's IDAT data): matplotlib's PDF backend would encode the pixels
    again, with PIL's slow filter search (0.4 s for the office's 21 plans). Other renderers get its pixels."""

    def __init__(self, picture: RowStream, corner: tuple[float, float]) -> None:
        super().__init__()
        self._picture = picture
        self._corner = corner

    def draw(self, renderer: RendererBase) -> None:
        figure = self.get_figure(root=True)
        x, y = figure.dpi_scale_trans.transform(self._corner)
        file = getattr(renderer, "file", None)  # a PDF renderer's file (also through matplotlib's MixedModeRenderer)
        if not isinstance(file, PdfFile):
            gc = renderer.new_gc()
            rgb = self._picture.rgb()[::-1]  # renderers take rows bottom-up
            renderer.draw_image(gc, x, y, np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)]))
            gc.restore()
            return
        p = self._picture
        scale = 72.0 / renderer.image_dpi  # [pt per pixel]: the figure's own resolution (a PDF is drawn at 72 dpi)
        file.output(Op.gsave, p.width * scale, 0, 0, p.height * scale, x, y, Op.concat_matrix)
        # /L: the data's length (PDF 2.0; older readers ignore it), so that no reader need find the end by EI
        file.write(b"BI /W %d /H %d /CS /RGB /BPC 8 /F /Fl /DP << /Predictor 15 /Colors 3 /BitsPerComponent 8 "
                   b"/Columns %d >> /L %d ID\n%b\nEI\n" % (p.width, p.height, p.width, len(p.data), p.data))
        file.output(Op.grestore)
