"""Log readers: DataFlash binary (``.bin``), DataFlash text (``.log``) and MAVLink telemetry (``.tlog``).

The entry point is :func:`read_raw`, which detects the format from the file's
*content* (never its name) and returns a :class:`RawLog`: one table of scaled
columns per message type, exact message counts, warnings and metadata.  The
tidy SI model is built on top of it by :mod:`logcheck.logs.tidy`;
:func:`read_flight` does both steps for one file.

Formats and their readers:

``dataflash-bin``
    :mod:`logcheck.logs.dataflash_bin`, a vectorised numpy decoder.
``dataflash-text``
    :mod:`logcheck.logs.dataflash_text`.
``tlog``
    :mod:`logcheck.logs.tlog`, MAVLink decoding by pymavlink.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import LogFormatError, input_error

__all__ = ["RawLog", "read_raw", "read_flight", "sniff_format", "FORMATS"]

FORMATS = ("dataflash-bin", "dataflash-text", "tlog")


@dataclass
class RawLog:
    """What a reader recovered from one log file.

    Attributes
    ----------
    path : Path
        The file read.
    format : str
        ``"dataflash-bin"``, ``"dataflash-text"`` or ``"tlog"``.
    tables : dict[str, dict[str, numpy.ndarray]]
        Per message type (DataFlash name, or MAVLink message name), its columns
        with format-character scaling applied, plus ``time_s`` (float seconds
        since autopilot boot, non-decreasing within each table: a message
        stamped earlier than its predecessor of the same type, e.g. jitter at
        a reboot boundary, takes the predecessor's time; see each reader for
        how untimestamped messages and reboots are handled).  String fields are
        object arrays of ``str``; DataFlash ``a`` fields are ``(n, 32)`` int16.
    counts : dict[str, int]
        Exactly how many messages of each type the file holds (for tlogs: all
        decoded MAVLink messages of all systems; for DataFlash: every whole
        message recovered).
    units : dict[str, dict[str, str]]
        Unit label per type and column where one is known ('' otherwise).
    warnings : list[str]
        One line each.
    meta : dict
        Reader details: ``start_s``, ``end_s``, ``clock``, ``bytes_skipped``,
        ``formats`` (DataFlash FMT table), ``firmware`` strings seen, ...
    """

    path: Path
    format: str
    tables: dict[str, dict[str, Any]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    units: dict[str, dict[str, str]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_messages(self) -> int:
        """Total number of messages in the file."""
        return int(sum(self.counts.values()))


#: Largest log read (bytes).  Real DataFlash logs reach a few GB on big SD cards; beyond this the file
#: is refused before any memory is allocated for it.
MAX_LOG_BYTES = 16 * 1024**3


#: Files at least this large are memory-mapped rather than read (when read whole).
_MAP_BYTES = 8 * 1024**2


def _read_bytes(path: Path, limit: int | None = None):
    """The content of a regular file (its first ``limit`` bytes if given); devices, pipes, sockets and directories are refused unopened."""
    import stat

    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise input_error(path, "is a directory, not a log file", LogFormatError)
        if not stat.S_ISREG(st.st_mode):
            # /dev/zero would be read for ever, a FIFO would block: refuse before opening
            raise input_error(path, "is not a regular file (a device, pipe or socket), not a log file",
                              LogFormatError)
        if st.st_size > MAX_LOG_BYTES:
            raise input_error(path, f"is {st.st_size / 1e9:.1f} GB, larger than the {MAX_LOG_BYTES / 1e9:.0f} GB "
                              "logcheck reads", LogFormatError)
        with open(path, "rb") as fh:
            if limit is None and st.st_size >= _MAP_BYTES:
                import mmap

                try:
                    # mapped, not copied: the binary reader drops the pages it has passed over, so a large
                    # log never sits in memory whole
                    return mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
                except (OSError, ValueError):
                    pass
            # never read(MAX_LOG_BYTES): that reserves the whole bound up front
            return fh.read(st.st_size + 1 if limit is None else min(limit, st.st_size + 1))
    except FileNotFoundError:
        raise input_error(path, "no such file", LogFormatError) from None
    except PermissionError:
        raise input_error(path, "permission denied", LogFormatError) from None
    except IsADirectoryError:
        raise input_error(path, "is a directory, not a log file", LogFormatError) from None
    except NotADirectoryError:
        raise input_error(path, "no such file (a part of the path is not a directory)", LogFormatError) from None
    except OSError as exc:
        raise input_error(path, f"cannot read ({exc.strerror or exc})", LogFormatError) from None


def sniff_format(data: bytes) -> str | None:
    """Detect the log format of ``data`` from its content.

    Returns ``"dataflash-bin"``, ``"dataflash-text"``, ``"tlog"`` or None.
    The checks, in order:

    * DataFlash binary: a structurally valid FMT message (``A3 95 80`` header,
      printable name, known format characters, length consistent with the
      format) in the first 64 KiB, or a header ``A3 95`` at offset 0 followed by
      a valid FMT later (logs that start mid-stream);
    * DataFlash text: a line starting ``FMT,`` in the first 8000 bytes whose
      fields parse as a format definition;
    * tlog: at least three consecutive records of an 8-byte big-endian
      timestamp (years 1990-2100 in microseconds) followed by a MAVLink v1/v2
      frame whose length chains to the next record.
    """
    from .dataflash_bin import looks_like_dataflash_bin
    from .dataflash_text import looks_like_dataflash_text
    from .tlog import looks_like_tlog

    if not data:
        return None
    if looks_like_dataflash_bin(data):
        return "dataflash-bin"
    if looks_like_dataflash_text(data):
        return "dataflash-text"
    if looks_like_tlog(data):
        return "tlog"
    return None


_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a zip archive"),
    (b"\x1f\x8b", "a gzip archive"),
)


#: Bytes read to detect a file's format (every check looks at the first 64 KiB, an FMT there may run on by 89).
_SNIFF_BYTES = (1 << 16) + 128


def read_raw(path: str | os.PathLike, data: bytes | None = None) -> RawLog:
    """Read any supported log into a :class:`RawLog`, detecting the format from the content.

    Parameters
    ----------
    path : path-like
        The log file (read, never modified).
    data : bytes, optional
        The file's content, if already in memory (``path`` is then only used in messages).

    Raises
    ------
    LogFormatError
        ``"<path>: <problem>"`` when the file is empty, unreadable, not a
        recognised log (random bytes, a picture...) or nothing could be recovered.
    """
    path = Path(path)
    if data is None:
        # every format check looks at the first 64 KiB only; a tlog is then streamed from the file, never held whole
        head = _read_bytes(path, limit=_SNIFF_BYTES)
        if len(head) == _SNIFF_BYTES and sniff_format(head) == "tlog":
            from .tlog import read_tlog_file

            raw = read_tlog_file(path)
            if raw.n_messages == 0:
                raise input_error(path, "looks like tlog but no whole message could be recovered", LogFormatError)
            return raw
        data = head if len(head) < _SNIFF_BYTES else _read_bytes(path)
    if len(data) == 0:
        raise input_error(path, "empty file, not a log", LogFormatError)
    mapped = not isinstance(data, (bytes, bytearray, memoryview))
    head = data[:_SNIFF_BYTES] if mapped else data
    fmt = sniff_format(head)
    if mapped and fmt != "dataflash-bin":
        data = data[:]  # the text and tlog readers work on bytes
    if fmt is None:
        for magic, what in _MAGIC:
            if head.startswith(magic):
                raise input_error(path, f"not a log: the content is {what}", LogFormatError)
        raise input_error(
            path,
            "no log format recognised in the content (not DataFlash binary, DataFlash text or a MAVLink tlog)",
            LogFormatError,
        )
    if fmt == "dataflash-bin":
        from .dataflash_bin import read_dataflash_bin

        raw = read_dataflash_bin(path, data)
    elif fmt == "dataflash-text":
        from .dataflash_text import read_dataflash_text

        raw = read_dataflash_text(path, data)
    else:
        from .tlog import read_tlog

        raw = read_tlog(path, data)
    if raw.n_messages == 0:
        raise input_error(path, f"looks like {fmt} but no whole message could be recovered", LogFormatError)
    return raw


def read_flight(path, **kwargs):
    """Read one log file into the tidy :class:`~logcheck.flight.Flight`.

    Parameters
    ----------
    path : str or os.PathLike
        The log; its format is detected from the content, not the name.
    **kwargs
        Passed to :func:`logcheck.logs.tidy.build_flight`: ``raw=`` an
        already-read :class:`RawLog` of the same file, to skip reading it again.

    Returns
    -------
    logcheck.flight.Flight

    Raises
    ------
    LogFormatError
        When the file is not a log (see :func:`read_raw`).
    """
    from .tidy import build_flight  # numpy/pandas only when a flight is built

    return build_flight(Path(path), **kwargs)
