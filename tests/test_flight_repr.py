"""The short text and HTML summaries of a Flight (``repr`` and ``_repr_html_``).

A ``Flight`` holds tens of thousands of rows; printing one in a console or a
notebook must show what the log is and which tables it has, in about a
kilobyte, and nothing the log contains may reach a terminal or a notebook
unescaped.
"""

from __future__ import annotations

import dataclasses
import html

import pytest

import logcheck
from logcheck.flight import Flight
from conftest import SAMPLE_LOGS

SAMPLE = SAMPLE_LOGS / "sim_d092_s1.bin"
TABLES = ("position", "attitude", "rates", "velocity", "altitude", "throttle", "modes", "events", "armed",
          "landed_state", "errors")


@pytest.fixture(scope="module")
def flight() -> Flight:
    return logcheck.read_log(SAMPLE)


def test_repr_is_short_and_lists_every_table(flight):
    text = repr(flight)
    assert len(text) < 1500
    assert text.splitlines()[0] == "<Flight sim_d092_s1.bin>"
    lines = dict(line.split(None, 1) for line in text.splitlines()[1:])
    for name in TABLES:
        table = getattr(flight, name)
        assert lines[name] == f"{len(table)} rows x {table.shape[1]} columns"
    assert "dataflash-bin" in text
    assert flight.firmware in text
    assert f"{flight.duration_s:.1f} s" in text
    assert f"{len(flight.message_counts)} types" in text
    assert "time_s" not in text  # no table contents, only their sizes


def test_repr_of_a_tlog_names_its_format(flight):
    tlog = logcheck.read_log(SAMPLE_LOGS / "sim_d092_s1.tlog")
    text = repr(tlog)
    assert len(text) < 1500
    assert "tlog" in text and "landed_state" in text


def test_html_escapes_hostile_log_strings(flight):
    hostile = dataclasses.replace(flight, vehicle="<script>alert('x')</script>", firmware='Ardu"Copter" & <b>',
                                  frame="<img src=x onerror=alert(1)>")
    page = hostile._repr_html_()
    assert "<script>" not in page and "<img" not in page and "<b>" not in page
    assert html.escape("<script>alert('x')</script>") in page
    assert html.escape('Ardu"Copter" & <b>') in page
    assert page.startswith("<table>") and page.endswith("</table>")
    assert len(page) < 2000
    for name in TABLES:
        assert f"<th>{name}</th>" in page


def test_html_escapes_a_hostile_file_name(flight, tmp_path):
    hostile = dataclasses.replace(flight, path=tmp_path / "<script>x</script>.bin")
    page = hostile._repr_html_()
    assert "<script>" not in page
    assert "&lt;script&gt;x&lt;/script&gt;.bin" in page


def test_control_characters_and_long_strings_are_tamed(flight):
    hostile = dataclasses.replace(flight, firmware="\x1b]0;owned\x07" + "A" * 10_000, vehicle="\u202ecopter",
                                  path=flight.path.parent / ("d" * 500) / "x.bin")
    text = repr(hostile)
    assert len(text) < 1500
    assert "\x1b" not in text and "\x07" not in text and "\u202e" not in text
    assert "\\x1b" in text and "\\u202e" in text
    assert "x.bin" in text  # a long path keeps its end, the file name
    assert len(hostile._repr_html_()) < 2000


def test_missing_values_and_tables_do_not_break_the_summary(flight):
    bare = dataclasses.replace(flight, vehicle=None, firmware=None, frame=None, errors=None, meta={})
    text = repr(bare)
    assert "errors" in text
    lines = dict(line.split(None, 1) for line in text.splitlines()[1:])
    assert lines["vehicle"] == "-" and lines["errors"] == "-" and lines["duration"] == "-"
