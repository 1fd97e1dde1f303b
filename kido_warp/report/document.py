"""The planner's report as one PDF, written with matplotlib's PDF backend (docs/report.md says why)."""

from __future__ import annotations

import datetime
import io
from collections.abc import Iterable

import matplotlib
from matplotlib.backends.backend_pdf import PdfPages

from kido_warp.evaluation.labels import surface_labels
from kido_warp.evaluation.outputs import REPORT_FILE as REPORT_FILE
from kido_warp.evaluation.plots import PlanPicture, plot_style
from kido_warp.report.pages import add_footers, compliance_pages, cover_page, plan_page, schedule_page, surface_page
from kido_warp.report.record import RunRecord


def report_pdf(record: RunRecord, version: str, *, today: datetime.date | None = None,
               plans: Iterable[PlanPicture | None] | None = None) -> bytes:
    """The report of ``record`` as PDF bytes: cover, room plan, luminaire schedule, a page per measuring surface,
    the compliance table.

    Args:
        record: The run (:func:`kido_warp.report.record.run_record` or :func:`~kido_warp.report.record.read_run`).
        version: The kido version printed on the cover and the footers.
        today: The report's date (None: today).
        plans: The surfaces' plans as the PNG outputs drew them, in the surfaces' order, taken one by one as their
            pages are made (so they may still be drawn elsewhere while the first pages are); None, or a None
            item: drawn here.
    """
    labels = surface_labels(record.scene.surfaces)
    buffer = io.BytesIO()
    # matplotlib's default Type 3 fonts: searchable text (the glyphs carry their Unicode names), and 5x faster to
    # embed than TrueType (pdf.fonttype 42), whose subsetting by fontTools dominated (docs/report.md, "Time").
    with plot_style(), matplotlib.rc_context({"pdf.fonttype": 3}):
        pages = [cover_page(record, version, today or datetime.date.today()), plan_page(record),
                 schedule_page(record)]
        given = iter(plans if plans is not None else [None] * len(labels))
        pages += [surface_page(record, index, label, next(given)) for index, label in enumerate(labels)]
        pages += compliance_pages(record)
        add_footers(pages, record, version)
        with PdfPages(buffer, metadata=_metadata(record, version)) as pdf:
            for figure in pages:
                pdf.savefig(figure)
    return buffer.getvalue()


def _metadata(record: RunRecord, version: str) -> dict[str, str]:
    from kido_warp.report.pages import project_name

    return {"Title": f"Lighting report: {project_name(record)}", "Creator": f"kido_warp {version}",
            "Subject": "EN 12464-1 lighting design report"}
