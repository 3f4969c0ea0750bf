"""Bad input and corruption recovery of the readers, measured on real logs.

* a log cut at any byte keeps every whole message before the cut;
* 100 bytes changed at random in the 1.4 MB Copter 3.1.3 log lose at most 2 % of its messages
  (pymavlink's index stops at the first unknown type byte);
* an FMT that declares an absurd length, or a format too long for any message, is handled;
* fuzzing (hypothesis) with slices and mutations of real logs never raises anything but LogFormatError.
"""

from __future__ import annotations

import contextlib
import io
import tracemalloc
from functools import lru_cache

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from logcheck.errors import LogFormatError
from logcheck.logs import read_raw
from logcheck.logs.dataflash_bin import FMT_LEN, read_dataflash_bin
from logcheck.logs.tidy import flight_from_raw
from conftest import REAL_LOGS, real_log

AC313 = "ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin"


@lru_cache(maxsize=None)
def _full(name: str):
    p = real_log(name)
    data = p.read_bytes()
    return p, data, read_raw(p, data)


def _ends(raw):
    return {k: v + raw.meta["formats"][k]["length"] for k, v in raw.meta["offsets"].items()}


@pytest.mark.reallogs
def test_cut_at_any_byte_keeps_every_whole_message_before_the_cut():
    p, data, full = _full(AC313)
    ends = _ends(full)
    rng = np.random.default_rng(20261213)
    cuts = sorted(set(rng.integers(FMT_LEN * 3, len(data), 60).tolist())
                  | {FMT_LEN * 3 + k for k in range(6)} | {len(data) - k for k in range(1, 4)})
    for c in cuts:
        raw = read_dataflash_bin(p, data[:c])
        for k, e in ends.items():
            want = int((e <= c).sum())
            assert raw.counts.get(k, 0) == want, (c, k)
        # the values of the kept messages are the originals
        if "ATT" in raw.tables:
            n = raw.counts["ATT"]
            np.testing.assert_array_equal(raw.tables["ATT"]["Roll"], full.tables["ATT"]["Roll"][:n])
        # no corruption is reported for a clean cut: at most a note about the incomplete last message
        assert not any(w.startswith("skipped") for w in raw.warnings), (c, raw.warnings)


@pytest.mark.reallogs
def test_cut_inside_the_fmt_block_of_every_binary_log():
    for name in ("ac33dev_pxf_quad_nogps_althold_land_2014-10-20.bin", "ac402_chibios_quad_guided_hop_sample01.bin"):
        p, data, full = _full(name)
        ends = _ends(full)
        for c in (FMT_LEN + 1, 5 * FMT_LEN - 7, 20000, len(data) // 2 + 3):
            raw = read_dataflash_bin(p, data[:c])
            assert raw.counts == {k: int((e <= c).sum()) for k, e in ends.items() if (e <= c).any()}


def _flip(data: bytes, n: int, seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    b = bytearray(data)
    for q in rng.choice(len(b), n, replace=False):
        b[q] = (b[q] + int(rng.integers(1, 256))) % 256
    return bytes(b)


@pytest.mark.reallogs
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_100_flipped_bytes_lose_at_most_2_percent(seed):
    p, data, full = _full(AC313)
    bad = _flip(data, 100, seed)
    raw = read_dataflash_bin(p, bad)
    lost = full.n_messages - raw.n_messages
    assert 0 <= lost <= 0.02 * full.n_messages
    # the damage is reported: bytes skipped, or headers / FMT records repaired
    assert any(w.startswith("skipped") or "recovered" in w or "repaired" in w for w in raw.warnings)
    # every kept message sits at an offset where the clean log has a message of the same type
    for k, offs in raw.meta["offsets"].items():
        assert np.isin(offs, full.meta["offsets"][k]).all(), k
    # values are the originals except in messages that contain a flipped byte (at most 100)
    offs = raw.meta["offsets"]["IMU"]
    keep = np.isin(full.meta["offsets"]["IMU"], offs)
    differs = raw.tables["IMU"]["GyrX"] != full.tables["IMU"]["GyrX"][keep]
    assert differs.sum() <= 100
    # time stays monotonic per table despite corrupt timestamps
    for k, t in raw.tables.items():
        assert np.all(np.diff(t["time_s"]) >= -1.0), k


@pytest.mark.reallogs
def test_pymavlink_loses_far_more_on_the_same_flips(tmp_path):
    from pymavlink import DFReader

    p, data, full = _full(AC313)
    bad = _flip(data, 100, 1)
    f = tmp_path / "flipped.bin"
    f.write_bytes(bad)
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        ref = DFReader.DFReader_binary(str(f))
    ours = read_raw(f).n_messages
    assert ours >= 0.98 * full.n_messages
    assert sum(ref.counts) < ours  # pymavlink's index stops at the first unknown type byte


def _fmt_offset(data: bytes, name: bytes) -> int:
    i = 0
    while True:
        i = data.find(b"\xa3\x95\x80", i)
        assert i >= 0
        if data[i + 5 : i + 9].rstrip(b"\0") == name:
            return i
        i += 1


@pytest.mark.reallogs
def test_fmt_with_absurd_length_is_repaired_from_its_format():
    p, data, full = _full(AC313)
    i = _fmt_offset(data, b"ATT")
    b = bytearray(data)
    assert b[i + 4] == 19
    b[i + 4] = 250
    raw = read_dataflash_bin(p, bytes(b))
    assert any("declares length 250" in w and "using 19" in w for w in raw.warnings)
    assert raw.counts == full.counts
    np.testing.assert_array_equal(raw.tables["ATT"]["Pitch"], full.tables["ATT"]["Pitch"])


@pytest.mark.reallogs
def test_fmt_with_impossible_format_is_rejected_and_only_its_messages_are_lost():
    p, data, full = _full(AC313)
    i = _fmt_offset(data, b"CURR")
    b = bytearray(data)
    b[i + 9 : i + 25] = b"Z" * 16  # 16 x 64-byte strings: longer than any DataFlash message can be
    raw = read_dataflash_bin(p, bytes(b))
    assert "CURR" not in raw.counts
    expect = {k: v for k, v in full.counts.items() if k != "CURR"}
    assert raw.counts == expect
    assert raw.meta["bad_fmt_candidates"] >= 1
    assert any("skipped" in w for w in raw.warnings)


@pytest.mark.reallogs
def test_memory_is_bounded_by_file_size():
    p = real_log("ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin")
    data = p.read_bytes()
    tracemalloc.start()
    try:
        read_raw(p, data)
        _cur, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 12 * len(data)


def _fmt_block() -> bytes:
    """A block of FMT records from a sample log (the sample logs are part of the repository)."""
    from conftest import SAMPLE_LOGS

    data = (SAMPLE_LOGS / "sim_d092_s1.bin").read_bytes()
    first = data.find(b"\xa3\x95\x80")
    return data[first : first + FMT_LEN * 12]


def _hostile_bin(kind: str, size: int) -> bytes:
    rng = np.random.default_rng(17)
    if kind == "sync-pairs":  # A3 95 everywhere: a header candidate every 2 bytes
        return b"\xa3\x95" * (size // 2)
    if kind == "fmt-headers":  # A3 95 80 everywhere: FMT candidates that never validate
        return b"\xa3\x95\x80" * (size // 3)
    block = _fmt_block()
    if kind == "dense-headers":  # real FMTs, then random bytes with a header of a defined type every 8 bytes
        b = rng.integers(0, 256, size, dtype=np.uint8)
        pos = np.sort(rng.choice(size - 3, size // 8, replace=False))
        b[pos], b[pos + 1] = 0xA3, 0x95
        b[pos + 2] = rng.choice(sorted(set(block[3::FMT_LEN])), len(pos))  # the Type of each FMT record
        return block + b.tobytes()
    if kind == "one-fmt-repeated":
        return block[:FMT_LEN] * (size // FMT_LEN)
    if kind == "zeros":
        return block + bytes(size)
    raise ValueError(kind)


@pytest.mark.parametrize("kind", ["sync-pairs", "fmt-headers", "dense-headers", "one-fmt-repeated", "zeros"])
def test_memory_of_a_hostile_bin_is_bounded(kind):
    # header-like garbage makes the most index entries per byte (a header every 2 bytes at worst): the
    # reader's peak allocation stays a small multiple of the file whatever the garbage (tracemalloc peak
    # measured at these sizes: 1.3x for sync pairs, 7.0x for dense headers of defined types, whose chain
    # breaks every few messages, 2.0x or less for the others)
    data = _hostile_bin(kind, 500_000 if kind == "dense-headers" else 1_000_000)
    tracemalloc.start()
    try:
        try:
            raw = read_raw("hostile.bin", data)
        except LogFormatError:
            raw = None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * len(data) + 2e6, peak / len(data)
    if kind in ("one-fmt-repeated", "zeros"):
        assert raw is not None and raw.counts.get("FMT", 0) >= 1


@pytest.mark.reallogs
def test_text_log_cut_and_garbled_lines():
    p, data, full = _full("ac31_apm2_quad_fence_rtl_crash.log")
    cut = data[: len(data) // 2 + 7]
    raw = read_raw(p, cut)
    assert 0 < full.counts["ATT"] - raw.counts["ATT"] < full.counts["ATT"]
    lines = data.split(b"\n")
    lines[500] = b"CTUN, 12, abc, x"
    lines[600] = b"\x00\xff garbage \x13"
    raw2 = read_raw(p, b"\n".join(lines))
    assert raw2.n_messages >= full.n_messages - 2
    assert any("skipped" in w for w in raw2.warnings)


@pytest.mark.reallogs
def test_tlog_cut_and_flipped():
    p, data, full = _full("ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog")
    raw = read_raw(p, data[: len(data) - 1234])
    assert full.n_messages - 40 < raw.n_messages < full.n_messages
    assert any("ends inside a record" in w for w in raw.warnings)
    p, data, full = _full("ac357_pixhawk_quad_auto_missions_2018-09-17.tlog")
    raw2 = read_raw(p, _flip(data, 100, 7))
    assert raw2.n_messages >= 0.98 * full.n_messages
    assert raw2.meta["bad_frames"] > 0 and any("failed their CRC" in w for w in raw2.warnings)


@pytest.mark.parametrize("content,problem", [
    (b"", "empty file"),
    (b"\x89PNG\r\n\x1a\n" + bytes(200), "PNG image"),
    (np.random.default_rng(5).integers(0, 256, 50000, dtype=np.uint8).tobytes(), "no log format recognised"),
    (b"hello, world\n" * 100, "no log format recognised"),
])
def test_unrecognised_content_is_refused(tmp_path, content, problem):
    f = tmp_path / "thing.bin"
    f.write_bytes(content)
    with pytest.raises(LogFormatError) as exc:
        read_raw(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}: ") and problem in msg and "\n" not in msg


def _corpus():
    out = []
    if not REAL_LOGS.is_dir():
        return out
    for name in (AC313, "ac402_chibios_quad_guided_hop_sample01.bin", "ac31_apm2_quad_fence_rtl_crash.log",
                 "ac34dev_pixhawk_quad_disarmed_no_gps_fix.tlog"):
        p = REAL_LOGS / name
        if p.is_file():
            out.append(p.read_bytes()[:60000])
    return out


_CORPUS = _corpus()


@pytest.mark.skipif(not _CORPUS, reason="../shared/real_logs is absent: no fuzz corpus")
@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(which=st.integers(0, 3), start=st.integers(0, 60000), length=st.integers(0, 6000),
       flips=st.lists(st.tuples(st.integers(0, 5999), st.integers(0, 255)), max_size=20))
def test_fuzz_slices_of_real_logs(which, start, length, flips):
    src = _CORPUS[which % len(_CORPUS)]
    # half the examples keep the log's head (with its FMTs / first records), half are mid-stream slices
    chunk = bytearray(src[:length] if start % 2 == 0 else src[start : start + length])
    for pos, val in flips:
        if chunk:
            chunk[pos % len(chunk)] = val
    try:
        raw = read_raw("fuzz.bin", bytes(chunk))
    except LogFormatError as exc:
        assert str(exc).startswith("fuzz.bin: ")
        return
    assert raw.n_messages > 0
    assert raw.format in ("dataflash-bin", "dataflash-text", "tlog")
    for name, table in raw.tables.items():
        assert len(table["time_s"]) == raw.counts.get(name, len(table["time_s"])) or raw.format == "tlog"
    # the tidy layer copes with whatever survived
    f = flight_from_raw(raw)
    assert f.position.index.is_monotonic_increasing and f.attitude.index.is_monotonic_increasing


def test_signalling_nan_floats_are_read_as_quiet_nans():
    """A damaged float field can hold a signalling-NaN bit pattern; the reader hands it on as an ordinary NaN,
    so that no later cast or comparison raises NumPy's 'invalid value' RuntimeWarning far from the reader."""
    import warnings

    from logcheck.logs.dataflash_bin import _Fmt, decode_rows

    snan32 = bytes.fromhex("0100807f")  # 0x7f800001, little-endian: exponent all ones, quiet bit clear
    rows = np.frombuffer(snan32 + np.float32(1.5).tobytes() + bytes.fromhex("017c"), np.uint8)
    f32 = rows[:8].reshape(2, 4).copy()
    f16 = np.frombuffer(bytes.fromhex("017c") + np.float16(2.0).tobytes(), np.uint8).reshape(2, 2).copy()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.warns(RuntimeWarning):  # the raw bit pattern does warn on a cast: what the reader prevents
            np.frombuffer(snan32, "<f4").astype(np.float64)
        v = decode_rows(f32, _Fmt(200, "TST", 7, "f", ["V"], 7), ["V"])["V"]
        g = decode_rows(f16, _Fmt(201, "TSH", 5, "g", ["H"], 5), ["H"])["H"]
        v64 = v.astype(np.float64)
        assert np.isnan(v64[0]) and v64[1] == 1.5 and (v == v).tolist() == [False, True]
        assert np.isnan(g[0]) and g[1] == 2.0


def test_a_damaged_real_log_reads_without_numpy_warnings(tmp_path):
    import warnings

    from conftest import real_log
    from logcheck import read_log

    src = real_log("ac313_pixhawk_copter_loiter_circle_rtl_2014-10-18a.bin").read_bytes()
    rng = np.random.default_rng(0)
    b = np.frombuffer(src, np.uint8).copy()
    idx = rng.choice(b.size, b.size // 100, replace=False)  # 1 % of the bytes replaced
    b[idx] = rng.integers(0, 256, idx.size)
    p = tmp_path / "damaged.bin"
    p.write_bytes(b.tobytes())
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        f = read_log(p)
    assert len(f.attitude) > 1000 and any("skipped" in w or "recovered" in w or "repaired" in w for w in f.warnings)
