"""Benchmark: how much of a damaged log logcheck recovers, against pymavlink on the same damaged file.

For every real ``.bin`` and ``.tlog`` in ``../shared/real_logs`` and every seed,
it damages the file in memory and writes the damaged copy to a temporary
folder (the originals are never touched):

* ``flip P%``: ``round(P/100 * size)`` distinct bytes, chosen at random, each
  replaced by a different random value (P = 0.01, 0.1, 1);
* ``cut``: the file truncated at a random offset.

and reads it with logcheck (``read_raw`` then the tidy ``Flight``) and with
pymavlink (``DFReader_binary`` + ``recv_msg`` loop for ``.bin``,
``mavutil.mavlink_connection`` + ``recv_msg`` for ``.tlog``).

"Messages kept" is measured against the intact file:

* ``.bin``: a message counts as kept when the damaged read returns a message
  of the same type name at the same file offset as a message of the intact
  file (payload bytes may be damaged; a message invented from garbage or
  decoded under the wrong type does not count).  For pymavlink the offset of
  each message is the reader's offset after it minus the message length.
* ``.tlog``: per message type ``min(damaged count, intact count)``, summed.

For a cut ``.bin`` the reference is the intact file's messages that end
before the cut (what a perfect reader can keep); for a cut ``.tlog`` it is the
whole intact file (so the figure is also the fraction before the cut).

Each read runs under a wall-clock alarm (``--timeout``, default 60 s; a read
still running is a *hang*); any exception other than logcheck's one-line
``LogFormatError`` is a *crash*.  The output prints, per file and flip rate,
the median and worst kept fraction for logcheck and for pymavlink over the
seeds, and per rate the totals over all files; then the targets (1 %: >= 95 %,
0.1 %: >= 99 % on every .bin) and whether they are met.

Usage::

    .venv/bin/python benchmarks/bench_corruption.py [--seeds 10] [--rates 0.01,0.1,1] [--files PATTERN]
        [--no-pymavlink] [--timeout 60]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
REAL = ROOT.parent / "shared" / "real_logs"


class Hang(Exception):
    pass


def _alarm(_sig, _frm):
    raise Hang()


@contextlib.contextmanager
def time_limit(seconds: float):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def flip(data: bytes, rate_pct: float, seed: int) -> bytes:
    """``data`` with round(rate% of its bytes) distinct bytes replaced by a different value."""
    import numpy as np

    rng = np.random.default_rng(seed)
    n = max(1, int(round(len(data) * rate_pct / 100.0)))
    b = np.frombuffer(data, dtype=np.uint8).copy()
    pos = rng.choice(len(b), n, replace=False)
    b[pos] = (b[pos].astype(np.int64) + rng.integers(1, 256, n)) % 256
    return b.tobytes()


def cut(data: bytes, seed: int) -> bytes:
    import numpy as np

    rng = np.random.default_rng(seed)
    return data[: int(rng.integers(len(data) // 20, len(data)))]


def bin_keys_logcheck(raw) -> set:
    out = set()
    for name, offs in raw.meta.get("offsets", {}).items():
        base = name.split("#")[0]
        out.update((base, int(o)) for o in offs.tolist())
    return out


def count_keys(counts: dict) -> dict:
    out: dict = {}
    for k, v in counts.items():
        out[k.split("#")[0]] = out.get(k.split("#")[0], 0) + int(v)
    return out


def read_logcheck(path: Path):
    """(kind, keys-or-counts, n, seconds): kind is ok / refused / crash:<exc> / hang."""
    from logcheck.errors import LogFormatError
    from logcheck.logs import read_raw
    from logcheck.logs.tidy import flight_from_raw

    t0 = time.perf_counter()
    try:
        with time_limit(TIMEOUT):
            raw = read_raw(path)
            flight_from_raw(raw)
    except LogFormatError:
        return "refused", None, 0, time.perf_counter() - t0
    except Hang:
        return "hang", None, 0, time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - a crash is what is being counted
        return f"crash:{type(exc).__name__}: {exc}"[:160], None, 0, time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if raw.format == "dataflash-bin":
        return "ok", bin_keys_logcheck(raw), raw.n_messages, dt
    return "ok", count_keys(raw.counts), raw.n_messages, dt


@contextlib.contextmanager
def quiet_fds():
    """Silence file descriptors 1 and 2 (pymavlink's compiled indexer prints to them directly)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


def read_pymavlink(path: Path, is_bin: bool):
    sink = io.StringIO()
    t0 = time.perf_counter()
    keys: set = set()
    counts: dict = {}
    n = 0
    try:
        with time_limit(TIMEOUT), quiet_fds(), contextlib.redirect_stderr(sink), contextlib.redirect_stdout(sink):
            if is_bin:
                from pymavlink import DFReader

                r = DFReader.DFReader_binary(str(path))
                while True:
                    m = r.recv_msg()
                    if m is None:
                        break
                    keys.add((m.get_type(), int(r.offset - m.fmt.len)))
                    n += 1
            else:
                from pymavlink import mavutil

                r = mavutil.mavlink_connection(str(path), robust_parsing=True)
                while True:
                    m = r.recv_msg()
                    if m is None:
                        break
                    t = m.get_type()
                    if t == "BAD_DATA":
                        continue
                    counts[t] = counts.get(t, 0) + 1
                    n += 1
    except Hang:  # what was read before the alarm still counts
        return "hang", (keys if is_bin else counts), n, time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001 - messages returned before the crash still count
        return f"crash:{type(exc).__name__}: {exc}"[:120], (keys if is_bin else counts), n, time.perf_counter() - t0
    return "ok", (keys if is_bin else counts), n, time.perf_counter() - t0


def kept(ref, got) -> float:
    if got is None:
        return 0.0
    if isinstance(ref, set):
        return len(ref & got) / max(1, len(ref))
    total = sum(ref.values())
    return sum(min(v, got.get(k, 0)) for k, v in ref.items()) / max(1, total)


TIMEOUT = 60.0


def main(argv=None) -> int:
    global TIMEOUT
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--rates", default="0.01,0.1,1", help="flip rates in percent, comma-separated")
    ap.add_argument("--files", default="*", help="glob over ../shared/real_logs (default: every .bin and .tlog)")
    ap.add_argument("--no-pymavlink", action="store_true")
    ap.add_argument("--no-cut", action="store_true")
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args(argv)
    TIMEOUT = args.timeout
    rates = [float(r) for r in args.rates.split(",") if r.strip()]

    import numpy
    import pymavlink

    from logcheck import __version__

    print(f"logcheck {__version__}, pymavlink {getattr(pymavlink, '__version__', '?')}, numpy {numpy.__version__}, "
          f"python {sys.version.split()[0]}; {args.seeds} seeds; read timeout {TIMEOUT:g} s")
    files = sorted(p for p in REAL.glob(args.files) if p.suffix in (".bin", ".tlog")) if REAL.is_dir() else []
    if not files:
        print(f"no real .bin/.tlog logs in {REAL}; nothing to do")
        return 1
    damages = [(f"flip {r:g}%", r) for r in rates] + ([] if args.no_cut else [("cut", None)])
    summary: dict = {}
    crashes = hangs = 0
    with tempfile.TemporaryDirectory(prefix="logcheck-corrupt-") as tmp:
        for path in files:
            is_bin = path.suffix == ".bin"
            data = path.read_bytes()
            kind, ref, n_ref, _ = read_logcheck(path)
            if kind != "ok":
                print(f"{path.name}: intact file not read ({kind}); skipped")
                continue
            if not is_bin:
                # the reference for tlogs is the larger of the two readers' per-type counts on the intact file
                _k, pref, _n, _t = read_pymavlink(path, False)
                if pref:
                    ref = {k: max(v, pref.get(k, 0)) for k, v in ref.items()} | \
                          {k: v for k, v in pref.items() if k not in ref}
            n_ref = len(ref) if isinstance(ref, set) else sum(ref.values())
            lengths = {}
            if is_bin:
                from logcheck.logs import read_raw

                lengths = {k: v["length"] for k, v in read_raw(path).meta["formats"].items()}
            for label, rate in damages:
                ours, theirs, secs, notes = [], [], [], []
                for seed in range(args.first_seed, args.first_seed + args.seeds):
                    bad = flip(data, rate, seed) if rate is not None else cut(data, seed)
                    f = Path(tmp) / (path.stem + path.suffix)
                    f.write_bytes(bad)
                    k1, got, _n, dt = read_logcheck(f)
                    secs.append(dt)
                    if k1.startswith("crash"):
                        crashes += 1
                        notes.append(f"seed {seed} {k1}")
                    elif k1 == "hang":
                        hangs += 1
                        notes.append(f"seed {seed} hang")
                    want = ref
                    if rate is None and is_bin:  # a cut keeps at most the messages that end before it
                        want = {(k, o) for (k, o) in ref if o + lengths.get(k, 0) <= len(bad)}
                    ours.append(kept(want, got))
                    if not args.no_pymavlink:
                        k2, got2, _n2, _dt2 = read_pymavlink(f, is_bin)
                        theirs.append(kept(want, got2))
                        if k2 != "ok":
                            notes.append(f"seed {seed} pymavlink {k2}")
                summary.setdefault(label, []).append((path.name, is_bin, ours, theirs))
                pm = (f"pymavlink median {100 * statistics.median(theirs):6.2f}% worst {100 * min(theirs):6.2f}%"
                      if theirs else "")
                print(f"{path.name[:44]:44s} {label:11s} kept logcheck median {100 * statistics.median(ours):6.2f}% "
                      f"worst {100 * min(ours):6.2f}%  {pm}  (of {n_ref} msgs; logcheck max {max(secs):.2f} s)",
                      flush=True)
                for note in notes:
                    print(f"    {note}")
    print("\nper damage, over every file and seed (median / worst kept):")
    ok = True
    targets = {1.0: 0.95, 0.1: 0.99}
    for label, rate in damages:
        rows = summary.get(label, [])
        for fmt_name, sel in (("bin", True), ("tlog", False)):
            ours = [x for (_n, b, o, _t) in rows if b == sel for x in o]
            theirs = [x for (_n, b, _o, t) in rows if b == sel for x in t]
            if not ours:
                continue
            line = (f"  {label:11s} {fmt_name:5s} logcheck {100 * statistics.median(ours):6.2f}% / "
                    f"{100 * min(ours):6.2f}%")
            if theirs:
                line += f"   pymavlink {100 * statistics.median(theirs):6.2f}% / {100 * min(theirs):6.2f}%"
            if sel and rate in targets:
                met = min(ours) >= targets[rate]
                ok &= met
                line += f"   target worst >= {100 * targets[rate]:g}%: {'met' if met else 'NOT met'}"
            print(line)
    print(f"crashes {crashes}, hangs {hangs}")
    return 0 if ok and crashes == 0 and hangs == 0 else 2


if __name__ == "__main__":
    sys.exit(main())
