"""Writing a command's output files: checked before the work, committed whole after it.

Every command that writes files (``simulate``, ``reproduce``, ``verify``) checks its destinations
before it computes anything (:func:`check_file_destination`, :func:`check_dir_destination`) and
writes all its files with :func:`commit_files`: each file first goes to a temporary name in its
own directory, and only when every one of them is written are they renamed into place. A failed
or interrupted run therefore leaves every file that existed before as it was, and no temporary
file behind. A destination that exists and is not a regular file (a directory, a FIFO, a device,
a socket) is refused, never replaced; a symbolic link to a regular file is followed (the link
stays, its target gets the new content).
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path

from .validation import ParameterError

__all__ = ["OutputError", "check_file_destination", "check_dir_destination", "commit_files"]

_UMASK = os.umask(0)
os.umask(_UMASK)


class OutputError(ParameterError):
    """An output destination that cannot be written (the message names it and says why)."""


def _target(path: Path) -> Path:
    """The file a write to ``path`` replaces: ``path`` itself, or the target of a symbolic link."""
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe_dir(name: str, directory: Path, what: Path) -> None:
    """Create and remove a temporary directory in ``directory``: the only reliable test that files
    can be made there (``os.access`` says yes to root everywhere, /proc included)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".hmcacc-probe.", dir=directory))
    except OSError as exc:
        raise OutputError(f"{name} {str(what)!r}: cannot create files in {str(directory)!r} "
                          f"({exc.strerror or exc})") from None


def check_file_destination(name: str, path) -> Path:
    """Check that ``path`` can be written as a regular file; returns it as a :class:`Path`.

    Parameters
    ----------
    name : str
        The parameter that gave the path (for the message, e.g. ``"--csv"``).
    path : str or Path
        Destination.

    Raises
    ------
    OutputError
        For an empty path, an existing destination that is not a regular file (or a link to
        one), or a location where no file can be created (under a file, on a read-only or
        virtual file system).
    """
    if path is None or str(path) == "":
        raise OutputError(f"{name} must be a file path, got {path!r}")
    p = Path(path)
    t = _target(p)
    if os.path.lexists(t):
        mode = os.stat(t).st_mode if t.exists() else 0
        if not stat.S_ISREG(mode):
            kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                    else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                    else "a socket" if stat.S_ISSOCK(mode) else "a broken link" if not t.exists()
                    else "not a regular file")
            raise OutputError(f"{name} must be a regular file or a new path, got {str(p)!r}, which is {kind}")
        parent = t.parent
    else:
        parent = _nearest_existing(t.parent)
        if not parent.is_dir():
            raise OutputError(f"{name} {str(p)!r}: {str(parent)!r} is not a directory")
    _probe_dir(name, parent, p)
    return p


def check_dir_destination(name: str, path) -> Path:
    """Check that ``path`` is, or can be made, a directory to write into; returns it.

    Raises
    ------
    OutputError
        For an empty path, an existing non-directory, or a location where nothing can be created.
    """
    if path is None or str(path) == "":
        raise OutputError(f"{name} must be a directory path, got {path!r}")
    p = Path(path)
    if os.path.lexists(p) and not p.is_dir():
        raise OutputError(f"{name} must be a directory or a new path, got {str(p)!r}, which is not a directory")
    near = _nearest_existing(p)
    if not near.is_dir():
        raise OutputError(f"{name} {str(p)!r}: {str(near)!r} is not a directory")
    _probe_dir(name, near, p)
    return p


def commit_files(files: dict) -> None:
    """Write ``{path: text or bytes}`` whole: all to temporary files, then rename them all.

    Text is written as UTF-8 without newline translation. On any error (or an interrupt) before
    the renames, the temporary files are removed and every destination is left as it was.

    Raises
    ------
    OutputError
        If a destination is not a regular file, or a directory or temporary file cannot be
        made (nothing has been replaced then).
    """
    targets = []
    for path in files:
        p = Path(path)
        t = _target(p)
        if os.path.lexists(t) and not t.is_file():
            raise OutputError(f"output {str(p)!r} exists and is not a regular file; nothing was written")
        targets.append(t)
    temps = []
    try:
        for t, content in zip(targets, files.values()):
            try:
                t.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(prefix=f".{t.name}.", suffix=".tmp", dir=t.parent)
            except OSError as exc:
                raise OutputError(f"cannot write {str(t)!r}: {exc.strerror or exc}; nothing was written") from None
            temps.append((tmp, t))
            try:
                os.chmod(tmp, 0o666 & ~_UMASK)
                mode = "wb" if isinstance(content, bytes) else "w"
                with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as fh:
                    fh.write(content)
            except OSError as exc:
                raise OutputError(f"cannot write {str(t)!r}: {exc.strerror or exc}; nothing was written") from None
        for tmp, t in temps:
            os.replace(tmp, t)
        temps = []
    finally:
        for tmp, _ in temps:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
