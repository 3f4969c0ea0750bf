"""logcheck: stability analysis of ArduPilot multicopter flights.

The package is a library first; the ``logcheck`` command is a thin layer over it.
Heavy modules (numpy, pandas, scipy, matplotlib) are imported only when the
functions that need them are called, so ``import logcheck`` stays cheap.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__", "read_log"]


def read_log(path, **kwargs):
    """Read an ArduPilot log (DataFlash .bin/.log or MAVLink .tlog) into a :class:`~logcheck.flight.Flight`.

    The format is detected from the content, not the extension.  See
    :func:`logcheck.logs.read_flight` for the keyword arguments.
    """
    from .logs import read_flight

    return read_flight(path, **kwargs)
