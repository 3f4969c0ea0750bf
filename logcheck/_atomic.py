"""Atomic output: files and directories appear whole or not at all.

Everything logcheck writes (exports, reports, simulated logs) goes through
these helpers: data is written to a temporary name in the destination's own
directory, flushed, and moved into place with ``os.replace`` (directories are
swapped with one atomic ``renameat2(RENAME_EXCHANGE)`` where the kernel has
it, so the old complete folder stays in place until the new one replaces it).

Ownership of output folders
---------------------------
Every folder :func:`atomic_output_dir` creates holds a marker file,
:data:`MARKER` (``.logcheck-output.json``), recording that logcheck wrote it
and which files it wrote.  ``force=True`` (the CLI's ``--force``) replaces
only such folders, and only the files listed in their marker: files the user
added later are carried over into the new folder (hard links, so they are
never copied or lost), and a folder without the marker is refused with one
line.  Temporary names carry the writer's process id; a later run removes the
temporary folders (``.tmp-NAME.PID.*``, with a marker) and files
(``.tmp-NAME.PID.*``) of writers that are no longer running, and puts back a
previous output folder that a killed run had moved aside.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import socket
import tempfile
import time
from pathlib import Path
from typing import Iterator

from .errors import LogcheckError, input_error

__all__ = ["MARKER", "atomic_output_dir", "atomic_write_bytes", "atomic_write_text", "clean_stale_temporaries",
           "output_entries", "preflight_output_dir", "preflight_output_file", "read_marker"]

#: Name of the ownership marker in every output folder logcheck creates.
MARKER = ".logcheck-output.json"
_MARKER_KIND = "logcheck-output"


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _default_mode() -> int:
    """Permissions a plain ``open()`` would give a new file under the current umask."""
    return 0o666 & ~_umask()


def _host() -> str:
    try:
        return socket.gethostname()
    except OSError:  # pragma: no cover
        return ""


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except OSError:  # pragma: no cover
        return True
    return True


def _os_problem(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _absolute(path: str | os.PathLike) -> Path:
    """``path`` made absolute and normalised ('.' and '..' resolved lexically)."""
    return Path(os.path.abspath(os.fspath(path)))


def _check_parents(p: Path, shown: str) -> None:
    """Refuse a path whose existing ancestor is not a directory (``-o afile/out``)."""
    for anc in p.parents:
        if anc.exists() or anc.is_symlink():
            if not anc.is_dir():
                raise input_error(shown, f"{anc} is not a directory, so nothing can be written below it")
            if not os.access(anc, os.W_OK | os.X_OK) and anc == p.parent:
                raise input_error(shown, f"cannot write in {anc} (permission denied)")
            return


# --------------------------------------------------------------------------- marker


def read_marker(folder: str | os.PathLike) -> dict | None:
    """The ownership marker of ``folder`` as a dict, or None if absent or not logcheck's."""
    p = Path(folder) / MARKER
    try:
        if not p.is_file() or p.is_symlink() or p.stat().st_size > 1_000_000:
            return None
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("kind") != _MARKER_KIND or not isinstance(doc.get("files"), list):
        return None
    if not all(isinstance(f, str) for f in doc["files"]):
        return None
    return doc


def _write_marker(folder: Path, files: list[str], complete: bool) -> None:
    from . import __version__

    doc = {"kind": _MARKER_KIND, "note": "written by logcheck; --force replaces only the files listed here",
           "logcheck": __version__, "pid": os.getpid(), "host": _host(),
           "created_unix": round(time.time(), 3), "complete": bool(complete), "files": sorted(files)}
    (folder / MARKER).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def output_entries(folder: str | os.PathLike) -> list[str]:
    """Names in an output folder other than the marker (sorted)."""
    return sorted(p.name for p in Path(folder).iterdir() if p.name != MARKER)


def _foreign_entries(folder: Path, shown: str) -> list[str]:
    """Entries of an existing output ``folder`` that logcheck did not write (checked for ``force``)."""
    marker = read_marker(folder)
    if marker is None:
        raise input_error(shown, f"this folder was not created by logcheck (it has no {MARKER}); --force only "
                                 "replaces logcheck's own output folders: choose another folder or empty it yourself")
    ours = set(marker["files"])
    foreign = [n for n in output_entries(folder) if n not in ours]
    for n in foreign:
        q = folder / n
        if q.is_symlink() or not q.is_file():
            raise input_error(shown, f"holds {n!r}, which logcheck did not write and cannot carry over "
                                     "(not a regular file): move it away or choose another folder")
    return foreign


# --------------------------------------------------------------------------- preflight


def preflight_output_dir(final: str | os.PathLike, force: bool = False, option: str | None = None) -> Path:
    """Check that ``final`` can become an output folder, before any work; returns it made absolute.

    Refused (:class:`LogcheckError`, one line naming the path): the current
    directory or one of its parents (``-o .``), a path below a regular file,
    an existing non-directory or symbolic link, a non-empty folder without
    ``force``, and with ``force`` a folder logcheck did not create or one that
    holds a sub-folder logcheck did not write.
    """
    shown = f"{option} {os.fspath(final)}" if option else os.fspath(final)
    p = _absolute(final)
    cwd = _absolute(os.getcwd())
    if p == cwd or p in cwd.parents:
        raise input_error(shown, "is the current directory or one of its parents; give the name of a new "
                                 "or logcheck-made sub-folder instead")
    _check_parents(p, shown)
    if p.is_symlink():
        raise input_error(shown, "is a symbolic link; give the real folder")
    if p.exists():
        if not p.is_dir():
            raise input_error(shown, "exists and is not a directory")
        try:
            empty = not any(p.iterdir())
        except OSError as exc:
            raise input_error(shown, f"cannot list the folder ({_os_problem(exc)})") from None
        if not empty:
            if not force:
                raise input_error(shown, "output directory exists and is not empty (use --force to replace it)")
            _foreign_entries(p, shown)
    return p


def preflight_output_file(path: str | os.PathLike, force: bool = True, option: str | None = None) -> Path:
    """Check that ``path`` can be written as an output file, before any work; returns it made absolute.

    Refused: a path below a regular file, an existing directory, and an
    existing file when ``force`` is false.
    """
    shown = f"{option} {os.fspath(path)}" if option else os.fspath(path)
    if os.fspath(path).endswith(os.sep):
        raise input_error(shown, "names a directory; give a file name")
    p = _absolute(path)
    _check_parents(p, shown)
    if p.is_dir():
        raise input_error(shown, "is a directory; give a file name")
    if (p.exists() or p.is_symlink()) and not force:
        raise input_error(shown, "exists (use --force to overwrite it)")
    if p.exists() and not p.is_file():
        raise input_error(shown, "exists and is not a regular file")
    return p


# --------------------------------------------------------------------------- stale temporaries

_TMP_DIR_RE = re.compile(r"^\.tmp-(?P<name>.+)\.(?P<pid>\d+)\.[A-Za-z0-9_]{6,12}$")
_OLD_DIR_RE = re.compile(r"^\.tmp-old-(?P<name>.+)\.(?P<pid>\d+)$")


def clean_stale_temporaries(final: str | os.PathLike) -> list[Path]:
    """Remove what killed logcheck runs left beside ``final``; returns the paths removed or restored.

    * ``.tmp-<name>.<pid>.<random>`` folders holding a logcheck marker, and
      files of the same pattern, whose writing process has ended (same host);
    * ``.tmp-old-<name>.<pid>`` folders (a previous output moved aside while
      the new one was put in place): moved back to ``final`` when ``final`` is
      missing, removed otherwise.

    Anything else, and anything of a process still running, is left alone.
    """
    p = _absolute(final)
    parent = p.parent
    done: list[Path] = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return done
    host = _host()
    for q in sorted(entries, key=lambda e: not e.name.startswith(".tmp-old-")):  # old folders first
        m = _OLD_DIR_RE.match(q.name)
        if m and m["name"] == p.name:
            if q.is_symlink() or not q.is_dir() or _pid_alive(int(m["pid"])) or read_marker(q) is None:
                continue
            if read_marker(q).get("host", host) != host:
                continue
            if not p.exists():
                with contextlib.suppress(OSError):
                    os.replace(q, p)
                    done.append(p)
                    continue
            shutil.rmtree(q, ignore_errors=True)
            done.append(q)
            continue
        m = _TMP_DIR_RE.match(q.name)
        if not m or m["name"] != p.name or _pid_alive(int(m["pid"])) or q.is_symlink():
            continue
        if q.is_dir():
            marker = read_marker(q)
            if marker is None or marker.get("host", host) != host:
                continue
            shutil.rmtree(q, ignore_errors=True)
            done.append(q)
        elif q.is_file():
            with contextlib.suppress(OSError):
                q.unlink()
                done.append(q)
    return done


# --------------------------------------------------------------------------- files


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically and return the path.

    A path that cannot be a file (below a regular file, an existing
    directory, an unwritable folder) raises :class:`LogcheckError` naming it.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        preflight_output_file(path)
        raise input_error(path, "its folder cannot be created (a file is in the way)") from None
    except OSError as exc:
        raise input_error(path, f"cannot create its folder ({_os_problem(exc)})") from None
    if path.is_dir():
        raise input_error(path, "is a directory; give a file name")
    clean_stale_temporaries(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".tmp-{path.name}.{os.getpid()}.", dir=path.parent)
    except OSError as exc:
        raise input_error(path, f"cannot write ({_os_problem(exc)})") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, IsADirectoryError):
            raise input_error(path, "is a directory; give a file name") from None
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    return atomic_write_bytes(path, text.encode(encoding))


# --------------------------------------------------------------------------- folders


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2(RENAME_EXCHANGE)``); False where unsupported."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    return False


@contextlib.contextmanager
def atomic_output_dir(final: str | os.PathLike, force: bool = False) -> Iterator[Path]:
    """Yield a temporary directory that replaces ``final`` when the block succeeds.

    The checks of :func:`preflight_output_dir` apply (a non-empty ``final``
    needs ``force`` and must be a folder logcheck created).  Files in
    ``final`` that logcheck did not write are carried over into the new
    folder.  On an exception the temporary directory is removed and ``final``
    is left exactly as it was.  The new folder gets the marker :data:`MARKER`
    listing the files written in the block.
    """
    shown = os.fspath(final)
    p = preflight_output_dir(final, force=force)
    clean_stale_temporaries(p)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{p.name}.{os.getpid()}.", dir=p.parent))
    except OSError as exc:
        raise input_error(shown, f"cannot create the output folder ({_os_problem(exc)})") from None
    try:
        os.chmod(tmp, _default_mode() | 0o111 & ~_umask())
        _write_marker(tmp, [], complete=False)
        yield tmp
        names = output_entries(tmp)
        carried: list[str] = []
        if p.exists() and p.is_dir() and any(p.iterdir()):
            # re-checked now: the folder may have changed during the work
            for n in _foreign_entries(p, shown):
                if n in names:
                    raise input_error(shown, f"holds {n!r}, which logcheck did not write and would now replace: "
                                             "move it away or choose another folder")
                try:
                    os.link(p / n, tmp / n, follow_symlinks=False)
                except OSError as exc:
                    raise input_error(shown, f"cannot keep {n!r}, which logcheck did not write, in the new folder "
                                             f"({_os_problem(exc)}): move it away or choose another folder") from None
                carried.append(n)
        _write_marker(tmp, names, complete=True)
        if not p.exists():
            os.replace(tmp, p)
        elif _exchange(tmp, p):
            shutil.rmtree(tmp, ignore_errors=True)  # tmp now holds the previous output
        else:
            old = p.parent / f".tmp-old-{p.name}.{os.getpid()}"
            os.replace(p, old)
            os.replace(tmp, p)
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        if tmp.exists() and tmp.resolve() != p.resolve():
            shutil.rmtree(tmp, ignore_errors=True)
        raise
