"""No text in the PDF reports is set below 7 pt; a table too wide for that is split by columns, none lost."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pypdf = pytest.importorskip("pypdf")

from logcheck.report import Report  # noqa: E402
from logcheck.report.pdf import MIN_TABLE_PT, render_pdf  # noqa: E402

COMMITTED = Path(__file__).resolve().parents[1] / "reports" / "sim_d092_s1" / "results.json"


def _font_sizes(pdf: Path) -> set[float]:
    rd = pypdf.PdfReader(str(pdf))
    out = set()
    for pg in rd.pages:
        for operands, op in pypdf.generic.ContentStream(pg.get_contents(), rd).operations:
            if op == b"Tf":
                out.add(float(operands[1]))
    return out


@pytest.mark.slow
def test_the_sample_report_has_no_text_below_7_pt(tmp_path):
    if not COMMITTED.is_file():
        pytest.skip("the committed sample report is absent")
    from logcheck.report.analysis_report import build_report

    pdf = tmp_path / "r.pdf"
    render_pdf(build_report(json.loads(COMMITTED.read_text()), jobs=1), pdf)
    sizes = _font_sizes(pdf)
    assert sizes and min(sizes) >= MIN_TABLE_PT == 7.0


def test_a_wide_table_is_split_by_columns_with_its_key_repeated(tmp_path):
    cols = ["cell"] + [f"c{j:02d}" for j in range(30)]
    rows = [[f"row{i}"] + [f"{1000 * i + j:.6g}.123" for j in range(30)] for i in range(3)]
    r = Report(title="t")
    r.table(cols, rows, caption="Wide", align=["l"] + ["r"] * 30)
    pdf = tmp_path / "w.pdf"
    render_pdf(r, pdf)
    assert min(_font_sizes(pdf)) >= MIN_TABLE_PT
    text = "".join(p.extract_text() for p in pypdf.PdfReader(str(pdf)).pages)
    assert all(c in text for c in cols[1:]), "every column is shown"
    parts = text.count("Wide (")
    assert parts >= 2 and text.count("row2") == parts  # the key column in every part


@pytest.mark.slow
def test_no_near_empty_pages_in_the_committed_reports(tmp_path):
    from logcheck.report.analysis_report import build_report
    from logcheck.report.compare_report import build_report as build_comparison

    root = COMMITTED.parents[1]
    cmp_json = root / "compare-0.92-1.38-1.84" / "comparison.json"
    if not COMMITTED.is_file() or not cmp_json.is_file():
        pytest.skip("the committed reports are absent")
    for i, report in enumerate((build_report(json.loads(COMMITTED.read_text()), jobs=1),
                                build_comparison(json.loads(cmp_json.read_text())))):
        fills: list[float] = []
        n = render_pdf(report, tmp_path / f"r{i}.pdf", fills=fills)
        assert len(fills) == n and min(fills[:-1]) >= 0.3, [round(f, 2) for f in fills]

