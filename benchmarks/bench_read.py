"""Benchmark: logcheck's DataFlash binary reader against pymavlink's DFReader, same run, same files.

For each real ``.bin`` in ``../shared/real_logs`` and for a large DataFlash
file built here (>= 100 MB: the FMT block of a real log followed by its
message bodies repeated, written to a temporary directory), it measures

* logcheck: ``logcheck.logs.read_raw(path)`` - every message decoded into
  columns, scaling applied, time base built;
* pymavlink: ``DFReader_binary(path)`` (index) + a ``recv_msg()`` loop over
  every message that reads every field (``getattr`` on each column: DFReader
  decodes lazily, so not touching the fields would not be reading them);

and prints MB/s for both and the ratio.  Then it checks that the values are
identical: every field of a sample of messages (the first ``--check`` of each
file plus every 97th message) compared with logcheck's columns.

Usage::

    .venv/bin/python benchmarks/bench_read.py [--size-mb 100] [--repeat 3] [--check 20000]
    .venv/bin/python benchmarks/bench_read.py --pymavlink-seconds 60   # cap pymavlink on the big file

With ``--pymavlink-seconds`` pymavlink's loop on the big file stops after that
many seconds and its MB/s is computed from the bytes it consumed (the ratio is
then a throughput ratio, said so in the output).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import math
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
REAL = ROOT.parent / "shared" / "real_logs"


def build_big(src: Path, out: Path, size_mb: float) -> int:
    """Write ``out``: src's leading FMT block once, then src's remaining bytes repeated to >= size_mb MB."""
    from logcheck.logs import read_raw

    data = src.read_bytes()
    raw = read_raw(src, data)
    offs = raw.meta["offsets"]
    fmt_end = int(offs["FMT"].max()) + 89
    non_fmt = min(int(o.min()) for k, o in offs.items() if k != "FMT")
    head_end = min(fmt_end, non_fmt) if non_fmt > 0 else fmt_end
    head, body = data[:head_end], data[head_end:]
    # cut the body at the end of its last whole message so that repeats chain cleanly
    last_end = max(int(o.max()) + raw.meta["formats"][k]["length"] for k, o in offs.items())
    body = data[head_end:last_end]
    target = int(size_mb * 1e6)
    n = max(1, math.ceil((target - len(head)) / len(body)))
    with open(out, "wb") as fh:
        fh.write(head)
        for _ in range(n):
            fh.write(body)
    return out.stat().st_size


def time_logcheck(path: Path, repeat: int):
    from logcheck.logs import read_raw

    best = math.inf
    raw = None
    for _ in range(repeat):
        raw = None
        gc.collect()
        t0 = time.perf_counter()
        raw = read_raw(path)
        best = min(best, time.perf_counter() - t0)
    return best, raw


def time_pymavlink(path: Path, limit_s: float | None):
    from pymavlink import DFReader

    sink = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(sink), contextlib.redirect_stdout(sink):
        r = DFReader.DFReader_binary(str(path))
        n = 0
        while True:
            m = r.recv_msg()
            if m is None:
                break
            for c in m._fieldnames:
                getattr(m, c)
            n += 1
            if limit_s is not None and (n & 1023) == 0 and time.perf_counter() - t0 > limit_s:
                break
    dt = time.perf_counter() - t0
    consumed = r.offset if limit_s is not None else r.data_len
    return dt, n, consumed, sum(r.counts)


def check_values(path: Path, raw, first: int, stride: int = 97) -> tuple[int, int]:
    """Compare every field of a sample of pymavlink's messages with logcheck's columns; returns (checked, diffs)."""
    from pymavlink import DFReader

    sink = io.StringIO()
    with contextlib.redirect_stderr(sink), contextlib.redirect_stdout(sink):
        r = DFReader.DFReader_binary(str(path))
    cursor: dict[str, int] = {}
    checked = diffs = 0
    k = 0
    limit = first + 5000 * stride
    while k < limit:
        with contextlib.redirect_stderr(sink), contextlib.redirect_stdout(sink):
            m = r.recv_msg()
        if m is None:
            break
        name = m.get_type()
        i = cursor.get(name, 0)
        cursor[name] = i + 1
        if k < first or k % stride == 0:
            tab = raw.tables[name]
            for c in m._fieldnames:
                v, w = getattr(m, c), tab[c][i]
                w = w.tolist() if hasattr(w, "tolist") else w
                v = v.tolist() if hasattr(v, "tolist") else v
                if not (v == w or (isinstance(v, float) and math.isnan(v) and math.isnan(w))):
                    diffs += 1
            checked += 1
        k += 1
    return checked, diffs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size-mb", type=float, default=100.0, help="size of the built file (default 100)")
    ap.add_argument("--repeat", type=int, default=3, help="logcheck runs per file, best taken (default 3)")
    ap.add_argument("--check", type=int, default=20000, help="leading messages value-checked per file")
    ap.add_argument("--pymavlink-seconds", type=float, default=None,
                    help="cap pymavlink's loop on the big file (throughput from the bytes consumed)")
    ap.add_argument("--source", default="ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin",
                    help="real log whose bodies build the big file")
    args = ap.parse_args(argv)

    import numpy
    import pymavlink

    from logcheck import __version__

    print(f"logcheck {__version__}, pymavlink {getattr(pymavlink, '__version__', '?')}, numpy {numpy.__version__}, "
          f"python {sys.version.split()[0]}, {os.cpu_count()} cpu")
    files = sorted(REAL.glob("*.bin")) if REAL.is_dir() else []
    if not files:
        print(f"no real logs in {REAL}; nothing to do")
        return 1
    rows = []
    with tempfile.TemporaryDirectory(prefix="logcheck-bench-") as tmp:
        big = Path(tmp) / "big.bin"
        size = build_big(REAL / args.source, big, args.size_mb)
        print(f"built {big.name}: {size / 1e6:.1f} MB from {args.source}")
        for path in files + [big]:
            mb = path.stat().st_size / 1e6
            t_lc, raw = time_logcheck(path, args.repeat)
            limit = args.pymavlink_seconds if path == big else None
            t_pm, n_pm, consumed, n_index = time_pymavlink(path, limit)
            mbs_lc = mb / t_lc
            mbs_pm = consumed / 1e6 / t_pm
            checked, diffs = check_values(path, raw, args.check)
            partial = " (pymavlink capped: throughput over the bytes it read)" if limit else ""
            rows.append((path.name, mb, raw.n_messages, n_pm, t_lc, t_pm, mbs_lc, mbs_pm, mbs_lc / mbs_pm,
                         checked, diffs, partial))
            print(f"{path.name[:48]:48s} {mb:7.1f} MB  msgs logcheck {raw.n_messages:9d} pymavlink {n_pm:9d}  "
                  f"logcheck {t_lc:7.3f} s {mbs_lc:8.1f} MB/s  pymavlink {t_pm:7.2f} s {mbs_pm:6.2f} MB/s  "
                  f"ratio {mbs_lc / mbs_pm:6.1f}x  values checked {checked} msgs, {diffs} differ{partial}",
                  flush=True)
            raw = None
            gc.collect()
    worst = min(r[8] for r in rows)
    bad = sum(r[10] for r in rows)
    print(f"\nminimum ratio {worst:.1f}x (target >= 30x); value differences: {bad}")
    return 0 if bad == 0 else 2


if __name__ == "__main__":
    sys.exit(main())
