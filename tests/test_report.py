"""Report building blocks: HTML escaping and self-containment, PDF layout read back, CSV safety, atomic output."""

from __future__ import annotations

import csv
import io
import re

import numpy as np
import pytest

from logcheck.errors import LogcheckError
from logcheck.report import (
    Cell,
    Details,
    Report,
    Table,
    fmt_num,
    parse_formats,
    write_report_dir,
)
from logcheck.report import figures as F
from logcheck.report.html import render_html
from logcheck.report.pdf import render_pdf
from logcheck.report.tables import csv_text

EVIL = "<script>alert(1)</script>"
EVIL_MATH = "cost $x^2$ and $\\frac{a}{b}$ & \"quotes\" 'single'"


def evil_report(n_rows: int = 5) -> Report:
    r = Report(f"Report for {EVIL}.bin", subtitle=EVIL_MATH)
    r.heading(f"Heading {EVIL}")
    r.kv([("vehicle", EVIL), (EVIL, "value")])
    r.paragraph(f"Paragraph with {EVIL} and {EVIL_MATH}", style="note")
    r.bullets([EVIL, EVIL_MATH], style="warning")
    r.table(["a", EVIL], [[Cell(EVIL, mark="fail", title=EVIL), EVIL_MATH] for _ in range(n_rows)],
            caption=EVIL, note=EVIL, align=["l", "r"])
    t = np.linspace(0, 10, 200)
    fig = F.phase_timeline(t, np.sin(t), [(EVIL, 0, 5), ("hover", 5, 10)], flights=[(0, 0, 10)], title=EVIL_MATH)
    r.figure(fig, caption=EVIL, alt=EVIL)
    det = Details(EVIL, [Table(["t", "text"], [["1.0", EVIL]])])
    r.add(det)
    return r


def test_html_escapes_every_untrusted_string():
    html = render_html(evil_report())
    assert "<script" not in html.lower()
    assert "alert(1)</" not in html
    # Rendered as text wherever it appeared: title, h1, heading, kv, paragraph, list, table, caption, alt, details.
    assert html.count("&lt;script&gt;alert(1)&lt;/script&gt;") >= 12
    assert "&quot;quotes&quot;" in html and "&#x27;single&#x27;" in html


def test_html_is_self_contained():
    html = render_html(evil_report())
    assert "http://" not in html and "https://" not in html
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", html, flags=re.I)
    assert refs, "expected the figure's data URI and TOC links"
    for ref in refs:
        assert ref.startswith("data:image/png;base64,") or ref.startswith("#"), ref
    assert "url(" not in html.replace("data:image", "")  # no CSS-fetched resources
    assert "<style>" in html and "<link" not in html


def test_html_figure_is_a_decodable_png():
    import base64

    html = render_html(evil_report())
    m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    png = base64.b64decode(m.group(1))
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image as mpimg

    img = mpimg.imread(io.BytesIO(png), format="png")
    assert img.shape[0] > 100 and img.shape[1] > 300
    assert img[..., :3].std() > 0.05  # not a blank image


def test_duplicate_headings_get_unique_anchors():
    r = Report("t")
    for _ in range(3):
        r.heading("Takeoff")
        r.heading("Details", level=3)
    html = render_html(r)
    ids = re.findall(r'id="([^"]+)"', html)
    assert len(ids) == len(set(ids)) == 6
    toc = re.findall(r'href="#([^"]+)"', html)
    assert toc == ["takeoff", "takeoff-2", "takeoff-3"]


def test_pdf_pages_and_text_read_back(tmp_path):
    pypdf = pytest.importorskip("pypdf")
    r = evil_report(n_rows=150)  # long table: must split over pages
    out = tmp_path / "r.pdf"
    n = render_pdf(r, out)
    reader = pypdf.PdfReader(str(out))
    assert len(reader.pages) == n >= 3
    text = "\n".join(p.extract_text() for p in reader.pages)
    assert "Heading <script>alert(1)</script>" in text
    assert "$x^2$" in text  # drawn literally, not as mathtext
    assert text.count("page ") >= n  # footer on every page
    # The table header is repeated on continuation pages.
    pages_with_header = sum(1 for p in reader.pages if "<script>alert(1)</script>" in p.extract_text())
    assert pages_with_header >= 2


def test_pdf_empty_and_minimal_report(tmp_path):
    out = tmp_path / "e.pdf"
    assert render_pdf(Report("empty"), out) == 1
    assert out.read_bytes()[:5] == b"%PDF-"


def test_figures_survive_hostile_and_missing_data():
    curves = [{"label": EVIL_MATH, "times": [0, 0.1, 0.2, 0.3], "divergence": [0.0, 0.2, 0.35, 0.5],
               "fit_start": 0.05, "fit_end": 0.25, "lambda_max": 1.5},
              {"label": "yaw", "note": "phase too short: $12$ samples"},
              {"label": "nan", "times": [0, 1], "divergence": [np.nan, np.nan]}]
    for fig in (
        F.divergence_grid(curves, title=EVIL_MATH),
        F.displacement([], [], [], EVIL_MATH),
        F.phase_timeline([], [], []),
        F.spectrum_convergence(None, None, []),
        F.spectrum_convergence_multi([("0.92 $", [0, 1, 2], [[1, 2], [1.5, 2.5], [1.2, 2.2]])], ["x", "y"]),
        F.exponent_errorbars(["x", "y"], [{"label": EVIL_MATH, "values": [0.1, None], "lo": [0.0, None],
                                           "hi": [0.2, None], "hollow": [True, False]}]),
    ):
        png = F.figure_png(fig)
        assert png[:4] == b"\x89PNG" and len(png) > 2000


def test_plain_disables_mathtext():
    from matplotlib.text import Text

    s, ismath = Text()._preprocess_math(F.plain(EVIL_MATH))
    assert ismath is False and "$x^2$" in s


def test_csv_quotes_and_neutralises_formulas():
    text = csv_text(["a", "b", "c", "d"], [["=HYPERLINK(\"x\")", -1.5, None, float("nan")], ["a,b\nc", True, 3, "-2"]])
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == ["a", "b", "c", "d"]
    assert rows[1] == ["'=HYPERLINK(\"x\")", "-1.5", "", ""]
    assert rows[2] == ["a,b c", "true", "3", "-2"]  # numbers stay numbers


def test_fmt_num():
    assert fmt_num(None) == "\u2014" and fmt_num(float("nan")) == "\u2014"
    assert fmt_num(0.12345) == "0.123"
    assert fmt_num(1.39e-8) == "1.39e-08"
    assert fmt_num(12.345) == "12.3"
    # values of 1 and above keep their trailing zeros, so a column shows one precision
    assert [fmt_num(v) for v in (1.0, 1.3, 3.4, -2.5, 123.4, 9.996)] == ["1.00", "1.30", "3.40", "-2.50", "123", "10.0"]
    assert fmt_num(27001) == "27001" and fmt_num(np.int64(7)) == "7"  # counts stay integers
    assert fmt_num(27001, 6) == "27001"


def test_parse_formats():
    assert parse_formats("html, PDF,html") == ("html", "pdf")
    assert parse_formats(None) == ("html", "pdf", "json")
    with pytest.raises(LogcheckError, match="unknown format 'docx'"):
        parse_formats("html,docx")
    with pytest.raises(LogcheckError):
        parse_formats(" , ")


def test_write_report_dir_is_atomic_and_guarded(tmp_path):
    out = tmp_path / "rep"
    paths = write_report_dir(out, evil_report(), ("html",), {"results.json": "{}", "t.csv": b"a\n"})
    assert sorted(p.name for p in paths) == ["index.html", "results.json", "t.csv"]
    assert sorted(p.name for p in out.iterdir() if p.name != ".logcheck-output.json") == ["index.html", "results.json", "t.csv"]
    with pytest.raises(LogcheckError, match="--force"):
        write_report_dir(out, evil_report(), ("html",))
    write_report_dir(out, None, ("json",), {"results.json": "[]"}, force=True)
    assert sorted(p.name for p in out.iterdir() if p.name != ".logcheck-output.json") == ["results.json"]
    with pytest.raises(ValueError):
        write_report_dir(tmp_path / "x", None, (), {"../escape.txt": "no"})
    assert not (tmp_path / "escape.txt").exists() and not (tmp_path / "x").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


def test_table_max_rows_is_stated():
    r = Report("t")
    r.table(["i"], [[str(i)] for i in range(50)], max_rows=10)
    html = render_html(r)
    assert html.count("<tr>") == 11  # header + 10
    assert "Showing the first 10 of 50 rows." in html


def _squeezed_table(n_short: int):
    long_reason = "phase too short for x: 241 samples at the native 10 Hz (the estimator needs at least 500)"
    cols = ["channel", "preprocessing", "n", "dt (s)", "lambda (1/s)", "95% CI", "surrogate p", "R2", "m / lag",
            "fit (s)", "sens."][:n_short] + ["reason / note"]
    rows = [[f"ch{i}", "unwrap+detrend", "1201", "0.020", "no estimate", "[2.14, 3.02]", "0.125", "0.999", "6 / 36",
             "0.040-0.180", "13%"][:n_short] + [long_reason if i % 2 else "another reason"] for i in range(6)]
    r = Report("notes")
    r.table(cols, rows)
    return r, long_reason


def _first_page_text(r, tmp_path) -> str:
    pypdf = pytest.importorskip("pypdf")
    out = tmp_path / "n.pdf"
    render_pdf(r, out)
    return pypdf.PdfReader(str(out)).pages[0].extract_text()


def test_pdf_turns_a_squeezed_text_column_into_numbered_notes_when_the_table_then_fits(tmp_path):
    r, long_reason = _squeezed_table(9)
    text = _first_page_text(r, tmp_path)
    assert "[1] another reason" in text  # numbered in order of first appearance
    assert "[2] " + long_reason in text.replace("\n", " ")
    assert "unwrap+detrend" in text and "no estimate" in text and "[2.14, 3.02]" in text  # never wrapped
    assert text.count(long_reason[:30]) == 1  # each distinct note once
    assert text.count("ch3") == 1  # one table, not split


def test_pdf_keeps_a_text_column_in_the_table_when_the_table_is_split_anyway(tmp_path):
    r, long_reason = _squeezed_table(11)
    text = _first_page_text(r, tmp_path)
    assert "[1]" not in text  # no notes: the part holding the reasons has room for them
    assert text.count(long_reason[:30]) == 3 and text.count("another reason") == 3
    assert text.count("ch3") == 2  # the key column repeated in both parts
    assert "[2.14, 3.02]" in text and "0.040-0.180" in text
    assert render_html(r).count(long_reason) == 3


def test_log_parameters_are_shown_as_the_log_holds_them():
    from logcheck.report.analysis_report import _param_value

    # ArduPilot's float32 parameters, without the padding a fixed precision gave them (0.1500000)
    assert [_param_value(v) for v in (0.15, 4.5, 1.0, 3, 1e-05, 0.1234567891, "x")] == \
        ["0.15", "4.5", "1", "3", "1e-05", "0.1234568", "x"]


def test_flight_labels_of_close_flights_do_not_overlap():
    # five flights of a real tlog: the last two started 43 s apart in a 1,030 s log and their labels overlapped
    from logcheck.report import figures as F

    t = np.linspace(0.0, 1000.0, 500)
    starts = [100.0, 500.0, 900.0, 940.0, 960.0]
    fig = F.phase_timeline(t, np.sin(t), [], flights=[(i, s, s + 20) for i, s in enumerate(starts)])
    ax = fig.axes[0]
    labels = sorted((txt.get_position() for txt in ax.texts if "flight" in txt.get_text()), key=lambda xy: xy[0])
    assert [x for x, _ in labels] == starts
    rows = [y for _, y in labels]
    assert rows[0] == rows[1] == rows[2]  # far apart: one row
    assert len({rows[2], rows[3], rows[4]}) == 3  # 40 and 20 s apart: each on its own row


def test_events_without_a_style_of_their_own_are_told_apart():
    # a helicopter log: a mission's NAV_TAKEOFF item and the LAND mode were drawn with the same purple dashes
    from logcheck.report import figures as F

    t = np.linspace(0.0, 100.0, 200)
    ev = [(10.0, "ARMED"), (20.0, "NAV_TAKEOFF item"), (60.0, "LAND mode"), (70.0, "NAV_TAKEOFF item")]
    fig = F.phase_timeline(t, np.sin(t), [], events=ev)
    ax = fig.axes[0]
    style = {}
    for line in ax.get_lines():
        x = line.get_xdata()
        if len(x) == 2 and x[0] == x[1] and float(x[0]) in (10.0, 20.0, 60.0, 70.0):
            style[float(x[0])] = (line.get_color(), line.get_linestyle())
    assert style[20.0] == style[70.0]  # one event type, one style
    assert len({style[10.0], style[20.0], style[60.0]}) == 3
