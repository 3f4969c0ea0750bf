"""The PDF reports carry bookmarks: one per section heading, pointing at the heading's page, read back with pypdf."""

from __future__ import annotations

import pytest

pypdf = pytest.importorskip("pypdf")

from logcheck.report import Heading, Paragraph, Report  # noqa: E402
from logcheck.report.pdf import render_pdf  # noqa: E402
from logcheck.report.pdf_outline import add_outline  # noqa: E402

HOSTILE = "Flight (1) \\ ) >> endobj <script> é"


def _walk(reader, items, depth=0, out=None):
    out = [] if out is None else out
    for it in items:
        if isinstance(it, list):
            _walk(reader, it, depth + 1, out)
        else:
            out.append((depth, it.title, reader.get_destination_page_number(it) + 1))
    return out


def test_every_heading_is_a_bookmark_on_its_page(tmp_path):
    r = Report(title="t")
    r.heading("Summary")
    for _ in range(12):  # more than a third of the page, so the next section starts a new one
        r.paragraph("x " * 50)
    r.heading(HOSTILE, new_page=True)
    r.add(Heading("detail", level=3))
    for _ in range(120):
        r.add(Paragraph("a line of text " * 6))
    r.heading("Methods")
    pdf = tmp_path / "r.pdf"
    n = render_pdf(r, pdf)
    rd = pypdf.PdfReader(str(pdf))
    got = _walk(rd, rd.outline)
    assert [t for _, t, _ in got] == ["Summary", HOSTILE, "detail", "Methods"]
    assert [d for d, _, _ in got] == [0, 0, 1, 0]
    pages = [p for _, _, p in got]
    assert pages[0] == 1 and pages[1] == 2 and pages[2] == 2 and pages[3] > 2 and pages[3] <= n == len(rd.pages)
    assert rd.trailer["/Root"]["/PageMode"] == "/UseOutlines"


def test_no_entries_leave_the_file_as_written(tmp_path):
    r = Report(title="t")
    r.paragraph("only text")
    pdf = tmp_path / "r.pdf"
    render_pdf(r, pdf)
    before = pdf.read_bytes()
    assert add_outline(pdf, []) == 0 and pdf.read_bytes() == before
    assert pypdf.PdfReader(str(pdf)).outline == []
