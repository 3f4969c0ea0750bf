"""Every segmentation threshold has a validated range, and no array is sized from an unchecked time span."""

from __future__ import annotations

import math

import numpy as np
import pytest

import logcheck
from logcheck.cli import main
from logcheck.errors import LogcheckError, ParameterError
from logcheck.phases import SegmentParams, segment

from conftest import MISSION, make_flight, mission_flight, profile


def test_every_numeric_threshold_has_a_range_that_contains_its_default():
    ranges = SegmentParams.ranges()
    for name, default, _, _ in SegmentParams.describe():
        if isinstance(default, bool):
            assert name not in ranges
            continue
        lo, hi = ranges[name]
        assert lo <= default <= hi, name


@pytest.mark.parametrize("name", [n for n in SegmentParams.field_names() if n in SegmentParams.ranges()])
def test_values_outside_the_range_are_refused_naming_key_and_range(name):
    lo, hi = SegmentParams.ranges()[name]
    is_int = isinstance(getattr(SegmentParams(), name), int)
    bad = [hi + 1, lo - 1, 1e308, -1e308] + ([] if is_int else [math.inf, math.nan, 1e-300 if lo > 0 else -1e-300])
    for v in bad:
        with pytest.raises(ParameterError) as exc:
            SegmentParams().replace(**{name: v})
        msg = str(exc.value)
        assert name in msg and "\n" not in msg
        if not is_int or math.isfinite(v):
            assert f"[{lo}, {hi}]" in msg or "integer" in msg, msg
    if name not in ("touchdown_height_m", "hold_climb_min_m_s"):  # these are also bounded by a partner key
        assert getattr(SegmentParams().replace(**{name: hi}), name) == hi


def test_huge_integers_and_strings_are_one_line_errors():
    with pytest.raises(ParameterError, match="despike_samples"):
        SegmentParams().replace(despike_samples=10**400)
    with pytest.raises(ParameterError, match="smooth_window_s"):
        SegmentParams().replace(smooth_window_s="1e999")
    with pytest.raises(ParameterError, match="resample_hz: must be a number in \\[1.0, 100.0\\] Hz"):
        SegmentParams().replace(resample_hz="1e-300")


@pytest.mark.parametrize("item", ["smooth_window_s=1e308", "gap_split_s=1e308", "resample_hz=1e-300",
                                  "min_hover_s=inf", "despike_samples=1e308", "hover_ref_s=nan"])
def test_cli_set_out_of_range_is_exit_2_with_one_line(item, tmp_path, monkeypatch, capsys):
    t, z, x, _ = profile(MISSION)
    flight = make_flight(t, z, x, armed=[(102.0, True), (172.0, False)])
    monkeypatch.setattr(logcheck, "read_log", lambda p, **kw: flight)
    log = tmp_path / "m.bin"
    log.write_bytes(b"x")
    assert main(["segment", str(log), "--set", item]) == 2
    err = capsys.readouterr().err.strip()
    key = item.split("=")[0]
    assert key in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_a_timestamp_far_away_does_not_size_the_grid():
    """A damaged sample 1e12 s after the flight, inside the armed stretch: the gap is longer than
    max_interp_gap_s, so it is not interpolated across (which would ask for 1e13 samples); the
    flight is found as without it."""
    f, _ = mission_flight()
    ref = segment(f)
    g, _ = mission_flight()
    t = np.append(np.asarray(g.position.index, dtype=float), 1e12)
    z = np.append(g.position["z_m"].to_numpy(), 5.0)
    g2 = make_flight(t, z, np.append(g.position["x_m"].to_numpy(), 0.0), armed=[(102.0, True), (1e12 + 1, False)])
    seg = segment(g2)
    assert [(round(fl.start_s, 1), round(fl.end_s, 1)) for fl in seg.flights] == [
        (round(fl.start_s, 1), round(fl.end_s, 1)) for fl in ref.flights]
    assert max(gr.end_s for gr in seg.ground) < 1e3  # the lone sample makes no chunk of its own


def test_a_chunk_longer_than_the_grid_limit_is_refused():
    # one sample every 3000 s, never a gap over gap_split_s = 3600 s: 57000 s at 100 Hz is over the limit
    t = np.arange(0.0, 60000.0, 3000.0)
    f = make_flight(t, np.zeros(t.size))
    with pytest.raises(LogcheckError, match="synthetic.bin: .*more than 5000000 samples"):
        segment(f, {"gap_split_s": 3600.0, "resample_hz": 100.0})
