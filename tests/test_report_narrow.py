"""The HTML reports on a phone and on a desktop: no horizontal overflow of the page (headless Chromium).

Chromium's headless window is at least 500 px wide, so the report is loaded in an
iframe of the width under test and measured from inside it.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import chromium_executable

ROOT = Path(__file__).resolve().parents[1]
ANALYSIS = ROOT / "reports" / "sim_d092_s1" / "results.json"


def _overflow(exe: str, page: Path, width: int, tmp: Path) -> tuple[int, int, str]:
    folder = tmp / f"w{width}"
    folder.mkdir()
    shutil.copy(page, folder / "index.html")
    (folder / "outer.html").write_text(
        f"<!doctype html><html><body style='margin:0'><iframe id='f' src='index.html' "
        f"style='width:{width}px;height:3000px;border:0'></iframe><script>"
        "const f=document.getElementById('f');f.addEventListener('load',()=>{const d=f.contentDocument;"
        "const vw=d.documentElement.clientWidth;const bad=[];for(const el of d.body.querySelectorAll('*')){"
        "if(el.scrollWidth>vw+1&&getComputedStyle(el).overflowX=='visible'&&!el.closest('table'))"
        "bad.push(el.tagName+':'+el.scrollWidth);}"
        "document.body.setAttribute('data-probe',vw+'|'+d.documentElement.scrollWidth+'|'+bad.slice(0,5).join(','));"
        "});</script></body></html>")
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
           "--allow-file-access-from-files", f"--user-data-dir={folder / 'profile'}", "--virtual-time-budget=5000",
           "--window-size=1400,3000", "--dump-dom", (folder / "outer.html").as_uri()]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    m = re.search(r'data-probe="(\d+)\|(\d+)\|([^"]*)"', out.stdout)
    assert m, out.stderr[-1500:]
    return int(m.group(1)), int(m.group(2)), m.group(3)


@pytest.mark.parametrize("width", [390, 1280])
def test_analysis_and_comparison_reports_do_not_overflow(tmp_path, width):
    exe = chromium_executable()
    if exe is None:
        pytest.skip("headless Chromium not installed (apt-get install chromium; .ci/run does it)")
    if not ANALYSIS.is_file():
        pytest.skip("the committed sample report is absent")
    from logcheck.report.analysis_report import write_report

    write_report(json.loads(ANALYSIS.read_text()), tmp_path / "a", ("html",))
    pages = [tmp_path / "a" / "index.html"]
    cmp_page = ROOT / "reports" / "compare-0.92-1.38-1.84" / "comparison.json"
    if cmp_page.is_file():
        from logcheck.report.compare_report import write_comparison_report

        write_comparison_report(tmp_path / "c", json.loads(cmp_page.read_text()), ("html",))
        pages.append(tmp_path / "c" / "index.html")
    for page in pages:
        view, content, culprits = _overflow(exe, page, width, tmp_path / page.parent.name)
        assert content <= view, f"{page.parent.name} at {width} px: {content} px wide in {view} px ({culprits})"
