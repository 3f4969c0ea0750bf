"""Benchmark: peak memory of reading a large DataFlash log, and time/memory of reading garbage of the same size.

Part 1 builds a large ``.bin`` from a real log (the FMT block of
``--source`` once, then its message bodies repeated to ``--size-mb``, as
``bench_read.py`` does) in a temporary folder and runs, each in a child
process whose peak resident set size (``ru_maxrss`` from ``wait4``) is read:

* ``baseline``: the interpreter with numpy, pandas and logcheck imported, nothing read;
* ``read_log``: ``logcheck.read_log(path)``, the whole ``Flight``;
* ``info``: ``logcheck info path --json``.

It prints each peak in MB and as a multiple of the file size (target:
``read_log`` <= 2x).

Part 2 compares, at ``--garbage-mb``, reading a real log built the same way
with reading header-like garbage: ``A3 95`` repeated, ``A3 95 80`` repeated,
a real FMT block followed by random bytes with a header of a known type every
8 bytes on average, the same FMT record repeated, and zeros after a real FMT
block.  Each read runs in a child (time and peak RSS); the output gives the
ratios to the real log's (target: a small multiple).

Usage::

    .venv/bin/python benchmarks/bench_memory.py [--size-mb 118] [--garbage-mb 50] [--source NAME]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
REAL = ROOT.parent / "shared" / "real_logs"
PY = sys.executable


_HWM = ("\nimport atexit\n"
        "def _hwm():\n"
        "    for ln in open('/proc/self/status'):\n"
        "        if ln.startswith('VmHWM:'):\n"
        "            print('VmHWM', ln.split()[1], file=__import__('sys').__stderr__, flush=True)\n"
        "atexit.register(_hwm)\n")


def child(code: str, *args: str) -> tuple[float, float, int]:
    """Run ``python -c code args``; (seconds, peak RSS in MB, exit code).

    The peak is the child's own ``VmHWM`` read at exit (``ru_maxrss`` would
    carry over the parent's size across ``exec``).
    """
    t0 = time.perf_counter()
    p = subprocess.run([PY, "-c", _HWM + code, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                       text=True, cwd=str(ROOT / "benchmarks"))
    dt = time.perf_counter() - t0
    kb = [ln.split()[1] for ln in p.stderr.splitlines() if ln.startswith("VmHWM ")]
    return dt, (float(kb[-1]) / 1024.0 if kb else float("nan")), p.returncode


def make_file(kind: str, out: Path, size_mb: float, source: Path) -> int:
    """Build a benchmark file in a child process (so that this process stays small)."""
    code = ("import sys\nfrom pathlib import Path\nfrom bench_memory import _make\n"
            "_make(sys.argv[1], Path(sys.argv[2]), float(sys.argv[3]), Path(sys.argv[4]))\n")
    subprocess.run([PY, "-c", code, kind, str(out), str(size_mb), str(source)], check=True,
                   cwd=str(ROOT / "benchmarks"))
    return out.stat().st_size


def _make(kind: str, out: Path, size_mb: float, source: Path) -> None:
    if kind == "real":
        from bench_read import build_big

        build_big(source, out, size_mb)
        return
    data = source.read_bytes()
    first = data.find(b"\xa3\x95\x80")
    out.write_bytes(garbage(kind, int(size_mb * 1e6), data[first : first + 89 * 30]))


BASELINE = "import numpy, pandas, logcheck, logcheck.logs.tidy"
READ = "import sys; from logcheck import read_log; read_log(sys.argv[1])"
READ_RAW = ("import sys\nfrom logcheck.logs import read_raw\nfrom logcheck.errors import LogFormatError\n"
            "try:\n    read_raw(sys.argv[1])\nexcept LogFormatError:\n    pass\n")
INFO = "import sys; from logcheck.cli import main; sys.exit(main(['info', sys.argv[1], '--json']))"


def garbage(kind: str, size: int, fmt_block: bytes) -> bytes:
    import numpy as np

    rng = np.random.default_rng(0)
    if kind == "A3 95 repeated":
        return b"\xa3\x95" * (size // 2)
    if kind == "A3 95 80 repeated":
        return b"\xa3\x95\x80" * (size // 3)
    if kind == "dense random headers":
        b = rng.integers(0, 256, size, dtype=np.uint8)
        pos = np.sort(rng.choice(size - 3, size // 8, replace=False))
        b[pos] = 0xA3
        b[pos + 1] = 0x95
        b[pos + 2] = rng.choice([1, 3, 4, 5, 9, 129, 130, 131], len(pos))
        return fmt_block + b.tobytes()
    if kind == "one FMT repeated":
        return fmt_block[:89] * (size // 89)
    if kind == "zeros after FMTs":
        return fmt_block + bytes(size)
    raise ValueError(kind)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size-mb", type=float, default=118.0)
    ap.add_argument("--garbage-mb", type=float, default=50.0)
    ap.add_argument("--source", default="ac33dev_pixhawk_quad_loiter_acro_ekf_crash_log171.bin")
    args = ap.parse_args(argv)
    src = REAL / args.source
    if not src.is_file():
        print(f"{src} not found; nothing to do")
        return 1
    ok = True
    with tempfile.TemporaryDirectory(prefix="logcheck-mem-") as tmp:
        big = Path(tmp) / "big.bin"
        size = make_file("real", big, args.size_mb, src)
        mb = size / 1e6
        print(f"built {big.name}: {mb:.1f} MB from {args.source}")
        _t, base, _c = child(BASELINE)
        print(f"  baseline (imports only)  peak {base:7.1f} MB")
        for label, code in (("read_log", READ), ("info --json", INFO)):
            dt, peak, rc = child(code, str(big))
            ratio = peak / mb
            line = (f"  {label:24s} peak {peak:7.1f} MB = {ratio:4.2f}x the file, {(peak - base) / mb:4.2f}x above "
                    f"the imports ({dt:.1f} s, exit {rc})")
            if label == "read_log":
                met = ratio <= 2.0
                ok &= met
                line += f"   target <= 2x: {'met' if met else 'NOT met'}"
            print(line, flush=True)
        big.unlink()

        real_g = Path(tmp) / "real.bin"
        make_file("real", real_g, args.garbage_mb, src)
        t_real, m_real, _ = child(READ_RAW, str(real_g))
        print(f"\nreal log {real_g.stat().st_size / 1e6:.0f} MB: read_raw {t_real:.2f} s, peak {m_real:.0f} MB")
        real_g.unlink()
        for kind in ("A3 95 repeated", "A3 95 80 repeated", "dense random headers", "one FMT repeated",
                     "zeros after FMTs"):
            g = Path(tmp) / "garbage.bin"
            make_file(kind, g, args.garbage_mb, src)
            dt, peak, rc = child(READ_RAW, str(g))
            print(f"  {kind:24s} {g.stat().st_size / 1e6:4.0f} MB: {dt:6.2f} s ({dt / t_real:4.1f}x the real log), "
                  f"peak {peak:6.0f} MB ({peak / m_real:4.1f}x), exit {rc}", flush=True)
            g.unlink()
    return 0 if ok else 2


if __name__ == "__main__":
    sys.exit(main())
