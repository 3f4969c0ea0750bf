"""The comparison report: HTML/PDF/JSON/CSV from a comparison of synthetic logs."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

from logcheck.compare import compare_groups, groups_from_specs
from logcheck.compare.synthetic import write_synthetic_log
from logcheck.report.compare_report import comparison_csv, flights_csv, write_comparison_report

ANALYZER = "logcheck.compare.synthetic:synthetic_analyzer"
EVIL = '<script>alert("x")</script>&'


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cmp")
    rng = np.random.default_rng(3)

    def flight(scale):
        base = {"x": 0.42, "y": 0.45, "z": 0.37, "roll": 0.025, "pitch": 0.03, "yaw": 0.02}
        d = {p: {c: v * (scale if c in "xyz" else 1) * (1 + 0.03 * rng.standard_normal()) for c, v in base.items()}
             for p in ("takeoff", "hover", "landing")}
        d["displacement"] = {"x_amp_m": 0.2 * scale, "y_amp_m": 0.15 * scale}
        return d

    for i in range(3):
        write_synthetic_log(tmp / "light" / f"l{i}.json", [flight(1.0), flight(1.0)])
        write_synthetic_log(tmp / "heavy" / f"=h{i}.json", [flight(1.25)])
    write_synthetic_log(tmp / "single" / "s.json", [flight(1.5)])
    (tmp / "heavy" / "broken.json").write_text(json.dumps({"fail": f"bad block {EVIL}"}))
    groups = groups_from_specs([f"light={tmp}/light/*.json", f"{EVIL}={tmp}/heavy/*.json", f"solo={tmp}/single/*.json"],
                               ["light=0.92", f"{EVIL}=1.38", "solo=1.84"])
    res = compare_groups(groups, "light", {"seed": 0}, analyzer=ANALYZER, jobs=1, cache=False, model=False,
                         n_boot=300, n_perm=300)
    return res.to_dict()


@pytest.fixture(scope="module")
def report_dir(comparison, tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "report"
    written = write_comparison_report(out, comparison, ("html", "pdf", "json"))
    return out, written


def test_html_is_self_contained_and_escapes_log_strings(report_dir):
    html = (report_dir[0] / "index.html").read_text(encoding="utf-8")
    assert EVIL not in html and "&lt;script&gt;alert(&quot;x&quot;)&lt;/script&gt;&amp;" in html
    assert "bad block &lt;script&gt;" in html  # the failed log's error is listed, escaped
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", html)
    assert "<script" not in html.lower()
    # the paper-style table: arrows and percentages; the single-flight group is flagged
    assert "↑" in html and "overall stability change (Σ|%|)" in html
    assert "No significance claim for solo (1 flight)" in html
    assert html.count("data:image/png;base64,") == 4  # 3 strip plots + the displacement overlay


def test_report_directory_has_all_formats(comparison, report_dir):
    out, written = report_dir
    assert sorted(p.name for p in written) == ["comparison.csv", "comparison.json", "flights.csv", "index.html",
                                               "report.pdf"]
    data = json.loads((out / "comparison.json").read_text(encoding="utf-8"), parse_constant=pytest.fail)
    assert data["stats"] == comparison["stats"]
    from pypdf import PdfReader

    text = "".join(p.extract_text() for p in PdfReader(out / "report.pdf").pages)
    assert "Takeoff phase" in text and "Landing phase" in text and "Takeoff displacement" in text


def test_existing_directory_needs_force(comparison, tmp_path):
    from logcheck.errors import LogcheckError

    out = tmp_path / "rep"
    write_comparison_report(out, comparison, ("json",))
    (out / "keep.txt").write_text("x")
    with pytest.raises(LogcheckError, match="--force"):
        write_comparison_report(out, comparison, ("json",))
    assert (out / "keep.txt").exists()
    write_comparison_report(out, comparison, ("json",), force=True)
    # --force replaces what logcheck wrote; the file the user added stays
    assert sorted(p.name for p in out.iterdir() if p.name != ".logcheck-output.json") == [
        "comparison.csv", "comparison.json", "flights.csv", "keep.txt"]


def test_csv_tables_match_the_statistics(comparison):
    rows = list(csv.DictReader(io.StringIO(comparison_csv(comparison))))
    # 3 groups x 3 phases x 6 channels + 2 non-baseline groups x 3 phases overall rows
    assert len(rows) == 3 * 3 * 6 + 2 * 3
    heavy = [r for r in rows if r["cable"] == EVIL]
    assert heavy, "labels are kept (as text) in the CSV"
    r = next(r for r in rows if r["cable"] == "light" and r["phase"] == "hover" and r["channel"] == "z")
    assert float(r["mean"]) == pytest.approx(comparison["stats"]["light"]["hover"]["channels"]["z"]["mean"])
    ov = next(r for r in rows if r["cable"] == "solo" and r["phase"] == "takeoff" and r["channel"] == "overall")
    assert float(ov["pct_change"]) > 40 and ov["p_value"] == "" and ov["significant"] == ""
    frows = list(csv.DictReader(io.StringIO(flights_csv(comparison))))
    assert len(frows) == (6 + 3 + 1) * 3 * 6
    # log names starting with '=' cannot become spreadsheet formulas
    assert all(not r["log"].startswith("=") for r in frows)
    assert any(r["log"] == "'=h0.json" for r in frows)


def test_takeoff_displacement_overlay_has_one_line_per_flight(comparison):
    from logcheck.report.compare_report import displacement_figure

    fig = displacement_figure(comparison)
    ax_x, ax_y = fig.axes[:2]
    assert len(ax_x.get_lines()) - 1 == len(comparison["flights"]) == 10  # minus the zero line
    legend = [t.get_text() for t in ax_x.get_legend().get_texts()]
    assert legend[0].startswith("light (0.92") and len(legend) == 3
    # the plotted x trace is the flight's takeoff_displacement
    f0 = comparison["flights"][0]["takeoff_displacement"]
    np.testing.assert_allclose(ax_x.get_lines()[0].get_ydata(), f0["x_m"])


def test_a_report_written_again_takes_its_figures_from_the_cache(comparison, tmp_path, monkeypatch):
    # the cached re-run of a comparison: same results, so every figure comes from the cache, bytes unchanged
    from logcheck.cache import ResultCache
    import logcheck.report.deferred as D

    cache = ResultCache(tmp_path / "cache")
    first = tmp_path / "first"
    drawn = []
    real = D.render_spec
    monkeypatch.setattr(D, "render_spec", lambda *a: drawn.append(a) or real(*a))
    write_comparison_report(first, comparison, ("html", "pdf"), jobs=1, cache=cache)
    assert len(drawn) >= 3 and len(list((tmp_path / "cache").rglob("*.json"))) == len(drawn)  # one entry per figure
    drawn.clear()
    again = tmp_path / "again"
    write_comparison_report(again, comparison, ("html", "pdf"), jobs=1, cache=cache)
    assert drawn == []
    for name in ("index.html", "report.pdf"):
        assert (again / name).read_bytes() == (first / name).read_bytes()
    # and a report without the cache is the same too
    plain = tmp_path / "plain"
    write_comparison_report(plain, comparison, ("html",), jobs=1)
    assert (plain / "index.html").read_bytes() == (first / "index.html").read_bytes()
    # other results, other figures: nothing stale is reused
    changed = json.loads(json.dumps(comparison))
    changed["flights"] = changed["flights"][:-1]
    write_comparison_report(tmp_path / "changed", changed, ("html",), jobs=1, cache=cache)
    assert drawn, "a figure of different data was taken from the cache"


def test_a_damaged_figure_entry_is_drawn_again(comparison, tmp_path):
    from logcheck.cache import ResultCache, check_entry

    assert check_entry("figure", {"png_b64": "aGVsbG8=", "width_in": 6.0, "height_in": 3.0}) == "'png_b64' is not a PNG image"
    assert check_entry("figure", {"png_b64": "%%%", "width_in": 6.0, "height_in": 3.0}) == "'png_b64' is not base64"
    assert "size" in check_entry("figure", {"png_b64": "iVBORw0KGgo=", "width_in": None, "height_in": 3.0})
    cache = ResultCache(tmp_path / "cache")
    first = tmp_path / "first"
    write_comparison_report(first, comparison, ("html",), jobs=1, cache=cache)
    entries = sorted((tmp_path / "cache").rglob("*.json"))
    assert entries
    for p in entries:  # every entry damaged: the report is drawn from scratch, identical
        p.write_text(p.read_text().replace('"png_b64": "iVBOR', '"png_b64": "AAAAA'))
    again = tmp_path / "again"
    write_comparison_report(again, comparison, ("html",), jobs=1, cache=cache)
    assert (again / "index.html").read_bytes() == (first / "index.html").read_bytes()


def test_no_cache_stores_no_figures(comparison, tmp_path):
    from logcheck.cache import ResultCache

    write_comparison_report(tmp_path / "r", comparison, ("html",), jobs=1, cache=ResultCache(tmp_path / "c", enabled=False))
    assert not list((tmp_path / "c").rglob("*.json"))


def test_a_figure_key_follows_the_report_code(tmp_path, monkeypatch):
    # the analysis fingerprint leaves report/ out: an edited figure function must still miss the cache
    import shutil

    import logcheck.report as report_pkg
    import logcheck.report.figcache as F
    from logcheck.cache import ResultCache, code_fingerprint
    from logcheck.report.deferred import FigSpec

    copy = tmp_path / "report"
    shutil.copytree(Path(report_pkg.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert code_fingerprint(copy) == F.report_fingerprint()
    (copy / "figures.py").write_text((copy / "figures.py").read_text() + "\n# edited\n")
    edited = code_fingerprint(copy)
    assert edited != F.report_fingerprint()
    spec = FigSpec("exponent_errorbars", ([1.0, 2.0],), {})
    before = F.FigureCache(ResultCache(tmp_path / "c")).key(spec, 100)
    monkeypatch.setattr(F, "report_fingerprint", lambda: edited)
    assert F.FigureCache(ResultCache(tmp_path / "c")).key(spec, 100) != before


def test_a_missing_overall_change_says_why():
    # Real logs compared as cables: the summary said "hover: no estimate" for a group with all six channels
    # estimated, because the sum runs over the channels that every group shares and another group had none.
    from logcheck.report.compare_report import _no_overall_reason

    def phase(means, pcts, flagged=()):
        return {"channels": {c: {"mean": m, "vs_baseline": {"pct_change": p}} for c, m, p in zip("xyz", means, pcts)},
                "overall": {"overall_change_pct": None, "channels_flagged_near_zero_baseline": list(flagged)}}

    data = {"stats": {
        "B": {"none": phase([None] * 3, [None] * 3), "nobase": phase([0.4, 0.3, 0.2], [None] * 3),
              "unshared": phase([0.4, 0.3, 0.2], [-10.0, 5.0, None]),
              "nearzero": phase([0.4, 0.3, 0.2], [-10.0, 5.0, None], flagged=("x", "y"))}}}
    assert _no_overall_reason(data, "B", "A", "none") == "no estimate"
    assert "baseline A has no estimate" in _no_overall_reason(data, "B", "A", "nobase")
    assert _no_overall_reason(data, "B", "A", "unshared").startswith("not summed (2 channels with a change here")
    assert "indistinguishable from 0" in _no_overall_reason(data, "B", "A", "nearzero")
