"""Write MAVLink telemetry logs (``.tlog``) with pymavlink's message classes.

A tlog is the byte stream a ground station received, each packet preceded by
an 8-byte big-endian unsigned integer: the receive time in microseconds since
the Unix epoch.  This writer packs MAVLink 1 packets (as a Copter 3.2 link
would carry) from system 1, component 1 (the autopilot), numbering them with
one continuous sequence counter in file order.

The output is a pure function of the messages given: no wall clock is read,
and messages are sorted by their receive time with a stable sort.
"""

from __future__ import annotations

import struct


class TlogWriter:
    """Collect MAVLink messages with their receive times and render a ``.tlog``.

    Parameters
    ----------
    unix_start_s : float
        Unix time (s) that corresponds to autopilot boot; record timestamps are
        ``unix_start_s + t`` for a message added at boot time ``t``.
    src_system, src_component : int
        MAVLink source ids written into every packet header.
    """

    def __init__(self, unix_start_s: float, src_system: int = 1, src_component: int = 1):
        from pymavlink.dialects.v10 import ardupilotmega as mavlink

        self.mavlink = mavlink
        self.unix_start_s = float(unix_start_s)
        self.src_system = src_system
        self.src_component = src_component
        self._items: list[tuple[int, int, object]] = []

    def add(self, t_boot_s: float, msg) -> None:
        """Queue ``msg`` (a ``MAVLink_*_message`` instance) as received at boot time ``t_boot_s``."""
        t_us = int(round((self.unix_start_s + float(t_boot_s)) * 1e6))
        self._items.append((t_us, len(self._items), msg))

    def __len__(self) -> int:
        return len(self._items)

    def to_bytes(self) -> bytes:
        """Pack every queued message in time order, each behind its 8-byte timestamp."""
        mav = self.mavlink.MAVLink(None, srcSystem=self.src_system, srcComponent=self.src_component)
        out = bytearray()
        ts = struct.Struct(">Q")
        for t_us, _, msg in sorted(self._items, key=lambda it: (it[0], it[1])):
            out += ts.pack(t_us)
            out += msg.pack(mav)
            mav.seq = (mav.seq + 1) % 256  # what MAVLink.send() does after packing
        return bytes(out)
