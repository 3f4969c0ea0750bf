"""Benchmark: logcheck's vectorised tlog reader against pymavlink's ``recv_match``, same run, same files.

For each real ``.tlog`` in ``../shared/real_logs`` and for a large tlog built
here (>= 100 MB: the real tlogs' records, cut at their last whole record,
written one after the other again and again with their timestamps shifted so
that wall time keeps increasing, in a temporary directory), it measures

* pymavlink: ``mavutil.mavlink_connection(path, dialect="ardupilotmega")``
  and a ``recv_match()`` loop over every message (pymavlink decodes every
  field of every packet when it parses it);
* logcheck ``decode``: :func:`logcheck.logs.tlog.decode_messages` on the
  file's bytes - framing, CRC with CRC_EXTRA and every field of every valid
  packet of every system decoded into columns: the same work as the loop;
* logcheck ``read_raw``: the whole reader (vehicle filter, time base, tables);
  the tables' columns are decoded from the file when first used, so this is
  less work than the loop;
* logcheck ``columns``: ``read_raw`` and then every column of every table
  (all the fields of every vehicle message decoded, as pymavlink does);
* logcheck ``Flight``: ``read_raw`` + the tidy ``Flight`` (which decodes the
  columns it uses);

and prints seconds, the ratios against pymavlink, and whether the message
counts per type agree with pymavlink's.  Imports are done before timing, for
both.  Then the peak resident memory of reading each file into a ``Flight``
is measured in a fresh child process (``VmHWM``), next to the child's
resident size after its imports, and both are given as multiples of the file
size.

Measured 2026-12-17 (2 shared cores; the ratios are what is comparable between
runs): on the 102.5 MB built tlog pymavlink takes 95-160 s; logcheck is 74x
faster to decode everything, 68x to ``read_raw``, 53x to a ``Flight``, and
10x to ``read_raw`` plus every column (each column is a pass over the mapped
file; when the read decoded every column in one pass: 81x, 66x, 57x in a
run of the same day; pymavlink's time varies with the machine's load).  The peak of reading it into a ``Flight``
is 194-200 MB over runs, 1.89-1.95x the file, of which 111 MB are the
child's imports (0.81-0.87x above them; 269 MB, 2.63x, when every column
was decoded at read time).

2026-12-18 (pymavlink 65 s on the built tlog, a quieter machine), before and after the fixed costs
of the decoder were cut (a linear-map CRC for few packets, one sort of the ids, records viewed in
place, vectorised ``char[n]`` decoding): decode 44.7x -> 51.4x on the built tlog, 45.3x -> 54.5x on
ac357 (1.2 MB), 40.8x -> 50.2x on ac3x (2.7 MB), 11.5x -> 16.0x on ac34dev (48 KB, 1,280 messages:
about 1.2 ms against 29 ms, min of 30 calls, 23x; the issue asks for 30x on each real tlog, and the
rest of that file's time is fixed per-call costs spread over the framing's and decoder's steps).
Peak memory of the built tlog's ``Flight``: 1.93x the file.

How small files are timed (from the sixth session on).  Before, logcheck's calls were each
preceded by a run of the garbage collector and the best of 30 taken, while pymavlink ran once.
On a file read in a millisecond the collector's pass over the process's objects (pymavlink's
dialects, pandas) evicts the caches, and the call then mostly pays for fetching numpy's code
and data again; pymavlink's 30 ms hardly notice.  Both are now timed the same way, timeit's:
best of as many calls for each (90 for a file under 0.5 MB), the collector run before the series
and off during each call.  The cold case is printed beside it, both timed after a collection
before every call.  2026-12-18, after the decoder's fixed costs were cut again (opaque-record
gathers, columns as views of the records, one sort of size ranks, a list-and-bisect walk):
ac34dev 28.2-32.8x over nine runs (0.85-1.05 ms against 28.7-30.1 ms; a tenth, with 30 calls,
21.2x: another process's burst, which is why small files now get 90), cold 16.6-19.7x
(1.48-1.85 ms against 29.1-30.1 ms): at the issue's 30x, not clearly above it; ac357 67.8x, ac3x 62.7x, the 102.5 MB built tlog 56.7x
(pymavlink 66.6 s); peak memory of its ``Flight`` 1.90x the file.

Usage::

    .venv/bin/python benchmarks/bench_tlog.py [--size-mb 100] [--repeat 3]
    .venv/bin/python benchmarks/bench_tlog.py --pymavlink-seconds 60   # cap pymavlink on the big file

With ``--pymavlink-seconds`` pymavlink's loop on the big file stops after that
many seconds and its speed is taken over the bytes it consumed (said so in the output).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
REAL = ROOT.parent / "shared" / "real_logs"


def build_big(sources: list[Path], out: Path, size_mb: float) -> int:
    """Write ``out``: the sources' whole records again and again, timestamps shifted to keep increasing."""
    import numpy as np

    from logcheck.logs.mavlink_decode import crc_extra_of
    from logcheck.logs.mavlink_frame import frame_tlog

    parts = []
    for src in sources:
        data = src.read_bytes()
        u8 = np.frombuffer(data, np.uint8)
        fr = frame_tlog(u8, crc_extra_of)
        plen = fr.plen.astype(np.int64)
        ends = fr.pos + 8 + np.where(fr.v2, plen + 12 + 13 * (u8[fr.pos + 10] & 1), plen + 8)
        last = int(ends[-1])
        ts = fr.ts_us.astype(np.int64)
        parts.append((bytearray(data[:last]), fr.pos[fr.ts_ok], ts[fr.ts_ok]))
    target = int(size_mb * 1e6)
    written = 0
    t0 = int(parts[0][2][0])  # every copy starts where the previous one ended, plus a minute
    with open(out, "wb") as fh:
        while written < target:
            for buf, pos, ts in parts:
                b = np.frombuffer(buf, np.uint8).copy()
                new = ts - int(ts[0]) + t0
                b[pos[:, None] + np.arange(8)] = new.astype(">u8").view(np.uint8).reshape(-1, 8)
                fh.write(b.tobytes())
                written += len(b)
                t0 = int(new[-1]) + 60 * 10**6
    return out.stat().st_size


def time_pymavlink(path: Path, limit_s: float | None):
    """One pymavlink pass over ``path``: (seconds, message counts per type, bytes consumed)."""
    from pymavlink import mavutil

    t0 = time.perf_counter()
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    counts: dict[str, int] = {}
    n = 0
    while True:
        m = conn.recv_match()
        if m is None:
            break
        t = m.get_type()
        counts[t] = counts.get(t, 0) + 1
        n += 1
        if limit_s is not None and (n & 1023) == 0 and time.perf_counter() - t0 > limit_s:
            break
    dt = time.perf_counter() - t0
    consumed = conn.f.tell() if limit_s is not None else path.stat().st_size
    conn.close()
    return dt, counts, consumed


def _best(fn, repeat, cold: bool = False):
    """Best time of ``repeat`` calls of ``fn`` and its last result, timeit's way: the garbage collector
    runs before the series and is off during each call.  With ``cold`` it also runs before every call,
    which evicts the caches (the process holds pymavlink's dialects and pandas): a millisecond's work
    then pays for fetching numpy's code and data again."""
    best, out = math.inf, None
    gc.collect()
    for _ in range(repeat):
        out = None
        if cold:
            gc.collect()
        gc.disable()
        try:
            t0 = time.perf_counter()
            out = fn()
            best = min(best, time.perf_counter() - t0)
        finally:
            gc.enable()
    return best, out


def time_logcheck(path: Path, repeat: int):
    from logcheck.logs import read_raw
    from logcheck.logs.mavlink_decode import message_name
    from logcheck.logs.tidy import flight_from_raw
    from logcheck.logs.tlog import decode_messages

    t_dec, (fr, msgs) = _best(lambda: decode_messages(path.read_bytes()), repeat)
    counts = {message_name(k): len(v[0]) for k, v in msgs.items()}
    n_bad = int((~fr.ok & ~fr.unknown).sum())
    if n_bad:
        counts["BAD_DATA"] = n_bad
    fr = msgs = None
    t_raw, raw = _best(lambda: read_raw(path), repeat)
    t_all, _n = _best(lambda: _every_column(read_raw(path)), max(1, repeat - 1))
    t_fl, _f = _best(lambda: flight_from_raw(read_raw(path)), max(1, repeat - 1))
    return t_dec, t_raw, t_all, t_fl, counts, raw.n_messages


def _every_column(raw) -> int:
    """Decode every column of every table of ``raw``; the number of values."""
    return sum(len(tab[c]) for tab in raw.tables.values() for c in tab)


# VmHWM (the high-water mark of this process's own memory, reset by exec) rather than ru_maxrss, which
# Linux carries over from the forking parent: a benchmark holding a big file would inflate it.
_CHILD = r"""
import json, sys
from pathlib import Path
from logcheck.logs import read_raw
from logcheck.logs.tidy import build_flight
import numpy, pandas, pymavlink.dialects.v20.ardupilotmega
def hwm_kb():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
base = hwm_kb()
f = build_flight(Path(sys.argv[1]))
peak = hwm_kb()
print(json.dumps({"base_kb": base, "peak_kb": peak, "n": sum(f.message_counts.values())}))
"""


def child_rss(path: Path) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, str(path)], capture_output=True, text=True, check=True,
                         cwd=str(ROOT))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size-mb", type=float, default=100.0, help="size of the built tlog (default 100)")
    ap.add_argument("--repeat", type=int, default=3, help="logcheck runs per file, best taken (default 3)")
    ap.add_argument("--pymavlink-seconds", type=float, default=None,
                    help="cap pymavlink's loop on the big file (speed from the bytes it consumed)")
    ap.add_argument("--no-rss", action="store_true", help="skip the child-process memory measurements")
    ap.add_argument("--no-big", action="store_true", help="only the real tlogs (no built file)")
    ap.add_argument("--rss-only", action="store_true", help="only the memory measurements (no timing)")
    args = ap.parse_args(argv)

    import numpy
    import pymavlink
    from pymavlink import mavutil  # noqa: F401  (import before timing)
    from pymavlink.dialects.v10 import ardupilotmega as _a1  # noqa: F401
    from pymavlink.dialects.v20 import ardupilotmega as _a2  # noqa: F401

    import pandas  # noqa: F401  (the Flight needs it; imported before timing)

    import logcheck.logs.tidy  # noqa: F401
    from logcheck import __version__

    print(f"logcheck {__version__}, pymavlink {getattr(pymavlink, '__version__', '?')}, numpy {numpy.__version__}, "
          f"python {sys.version.split()[0]}, {os.cpu_count()} cpu")
    files = sorted(REAL.glob("*.tlog")) if REAL.is_dir() else []
    if not files:
        print(f"no real tlogs in {REAL}; nothing to do")
        return 1
    from logcheck.logs.tlog import decode_messages

    rows = []
    cold_rows = []
    ok_counts = True
    with tempfile.TemporaryDirectory(prefix="logcheck-bench-") as tmp:
        big = Path(tmp) / "big.tlog"
        if args.no_big:
            big = None
        else:
            size = build_big(files, big, args.size_mb)
            print(f"built {big.name}: {size / 1e6:.1f} MB from {', '.join(f.name for f in files)}")
        extra = [] if big is None else [big]
        print(f"{'file':40s} {'MB':>6s} {'msgs':>8s} {'pymavlink s':>11s} {'decode s':>9s} {'ratio':>6s} "
              f"{'read_raw s':>10s} {'ratio':>6s} {'columns s':>9s} {'ratio':>6s} {'Flight s':>9s} {'ratio':>6s} "
              "counts")
        for path in ([] if args.rss_only else files + extra):
            mb = path.stat().st_size / 1e6
            # small files: many runs, the minimum is steadier (a millisecond's call is easily caught by another
            # process on a shared machine: best of 30 gave 21x once where the usual was 30x)
            reps = args.repeat * (30 if mb < 0.5 else 1)
            t_dec, t_raw, t_all, t_fl, counts, n_raw = time_logcheck(path, reps)
            limit = args.pymavlink_seconds if path == big else None
            if mb < 0.5:  # a small file: pymavlink timed the same way, best of as many calls
                t_pm, (_t, pm_counts, consumed) = _best(lambda: time_pymavlink(path, None), reps)
                t_pm_cold, _o = _best(lambda: time_pymavlink(path, None), reps, cold=True)
                t_dec_cold, _o = _best(lambda: decode_messages(path.read_bytes()), reps, cold=True)
                cold_rows.append((path.name, t_pm_cold, t_dec_cold))
            else:
                t_pm, pm_counts, consumed = time_pymavlink(path, limit)
            frac = consumed / path.stat().st_size  # 1.0 unless capped
            t_pm_full = t_pm / frac
            same = "same" if (limit is None and pm_counts == counts) else ("n/a (capped)" if limit else "DIFFER")
            if limit is None and pm_counts != counts:
                ok_counts = False
            r = (path.name, mb, sum(counts.values()), t_pm_full, t_dec, t_pm_full / t_dec, t_raw, t_pm_full / t_raw,
                 t_fl, t_pm_full / t_fl, same, " (pymavlink capped: time scaled from the bytes it read)" if limit else "",
                 t_all, t_pm_full / t_all)
            rows.append(r)
            print(f"{r[0][:40]:40s} {mb:6.1f} {r[2]:8d} {r[3]:11.2f} {t_dec:9.3f} {r[5]:5.1f}x {t_raw:10.3f} "
                  f"{r[7]:5.1f}x {t_all:9.3f} {r[13]:5.1f}x {t_fl:9.3f} {r[9]:5.1f}x {same}{r[11]}", flush=True)
            gc.collect()
        if not args.no_rss:
            print("\npeak RSS of reading into a Flight (child process VmHWM; 'after imports' = its peak before reading)")
            for path in files + extra:
                mb = path.stat().st_size / 1e6
                m = child_rss(path)
                base, peak = m["base_kb"] / 1e3, m["peak_kb"] / 1e3
                print(f"{path.name[:40]:40s} {mb:6.1f} MB  after imports {base:7.1f} MB  peak {peak:7.1f} MB  "
                      f"peak/file {peak / mb:6.2f}  (peak - imports)/file {(peak - base) / mb:6.2f}", flush=True)
    for name, t_pm_cold, t_dec_cold in cold_rows:
        print(f"{name[:40]:40s} caches cold (the collector run before every call, best of {args.repeat * 30}): "
              f"pymavlink {t_pm_cold * 1e3:.2f} ms, decode {t_dec_cold * 1e3:.3f} ms, "
              f"ratio {t_pm_cold / t_dec_cold:.1f}x")
    if not rows:
        return 0
    worst = min(r[5] for r in rows)
    worst_raw = min(r[7] for r in rows)
    worst_all = min(r[13] for r in rows)
    worst_fl = min(r[9] for r in rows)
    print(f"\nminimum ratio: decode {worst:.1f}x, read_raw {worst_raw:.1f}x, columns {worst_all:.1f}x, "
          f"Flight {worst_fl:.1f}x (target >= 30x); "
          f"message counts {'agree with pymavlink' if ok_counts else 'DIFFER from pymavlink'}")
    return 0 if ok_counts else 2


if __name__ == "__main__":
    sys.exit(main())
