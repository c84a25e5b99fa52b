"""Every file the package writes, and every file it reads, through one place.

Writing (:func:`output`, :func:`atomic`, :func:`place`): the path is resolved; a symlink, a
folder, a device or a FIFO is refused, and so is one of the command's own inputs (``inputs``); a
file that exists and is not ours (``ours`` says) is refused with a message naming the parameter.
The content goes to a temporary file in the target's folder, which is renamed into place once
complete: a failed or interrupted write leaves the old file, never a partial or empty one.

Reading (:func:`read_bytes`, :func:`read_text`): the file must be a regular file (a FIFO would
hang, a device never end) and below a size limit, checked on the open file.
"""
from __future__ import annotations

import errno
import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterable, Optional

from .errors import ParameterError

# the largest file read whole: caches and databases of a long sweep stay far below this
READ_LIMIT = 512 * 1024 * 1024
TEXT_LIMIT = 64 * 1024 * 1024  # pair lists, sidecars
NAME_MAX = 200  # a written file's name (temporary prefix and sidecar suffix must fit in 255)


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def output(path, name: str, inputs: Iterable = (), ours: Optional[Callable[[Path], bool]] = None,
           what: str = "file") -> Path:
    """A path the package may write: absolute, in an existing writable folder, not a symlink nor
    anything but a regular file, not one of ``inputs``, and (where it exists) ours."""
    if path is None or not isinstance(path, (str, os.PathLike)) or not str(path):
        raise ParameterError(name, path, "must be a file path")
    target = Path(os.path.abspath(os.path.expanduser(str(path))))
    if len(target.name.encode("utf-8", "surrogateescape")) > NAME_MAX:
        raise ParameterError(name, str(path), f"its file name is longer than {NAME_MAX} bytes")
    if not target.parent.is_dir():
        raise ParameterError(name, str(path), f"its folder {target.parent} does not exist")
    if not os.access(target.parent, os.W_OK):
        raise ParameterError(name, str(path), f"its folder {target.parent} is not writable")
    try:
        st = os.lstat(target)
    except FileNotFoundError:
        st = None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise ParameterError(name, str(path), "is a symbolic link; give the file itself (a link is never written through)")
        if not stat.S_ISREG(st.st_mode):
            raise ParameterError(name, str(path), f"is {_kind(st.st_mode)}; give a {what} name")
    for other in inputs:
        if other is None:
            continue
        try:
            same = os.path.samefile(target, other) if st is not None else Path(os.path.realpath(other)) == target
        except OSError:
            same = False
        if same:
            raise ParameterError(name, str(path), f"is this command's input ({other}); choose another {what}")
    if st is not None and ours is not None and not ours(target):
        raise ParameterError(name, str(path), f"exists and is not a beadchain {what}; remove it or choose another name")
    return target


@contextmanager
def atomic(target: Path, name: str, mode: str = "w", **kw):
    """Write ``target`` (checked by :func:`output`) through a temporary file in its folder, renamed
    into place on success; on any failure the temporary goes and the target is untouched."""
    with staged(target, name, suffix=".part") as tmp, open(tmp, mode, **kw) as fh:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


@contextmanager
def staged(target: Path, name: str, suffix: Optional[str] = None):
    """A temporary path beside ``target`` (its suffix, or ``suffix``) for a writer that wants a file
    name (an animation writer); renamed to ``target`` on success, removed otherwise.  An OSError on
    the way (a full disk) is a ParameterError naming ``name``."""
    target = Path(target)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:40]}.",
                               suffix=target.suffix if suffix is None else suffix)
    os.close(fd)
    try:
        try:
            yield Path(tmp)
            os.replace(tmp, target)
        except OSError as exc:
            raise _write_error(name, target, exc) from None
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


def begins_with(path: Path, *prefixes: bytes, empty: bool = True) -> bool:
    """Does the file start with one of ``prefixes`` (an empty one counts as ``empty``)?  What the
    ``ours`` checks of :func:`output` ask of a file they may replace."""
    with open(path, "rb") as fh:
        head = fh.read(max(len(p) for p in prefixes))
    return empty if head == b"" else head.startswith(prefixes)


def write_text(target: Path, name: str, text: str):
    with atomic(target, name, "w", encoding="utf-8") as fh:
        fh.write(text)


def place(source: Path, target: Path, name: str):
    """Copy a finished file (e.g. a dump in a run folder) to ``target`` atomically (see atomic)."""
    import shutil

    with atomic(target, name, "wb") as out, open(source, "rb") as src:
        shutil.copyfileobj(src, out, 1 << 20)


def _write_error(name: str, target: Path, exc: OSError) -> ParameterError:
    if exc.errno == errno.ENOSPC:
        why = "the disk is full (nothing was written; the old file, if any, is untouched)"
    elif exc.errno == errno.EDQUOT:
        why = "the disk quota is exceeded (nothing was written)"
    else:
        why = f"could not be written ({exc.strerror or exc})"
    return ParameterError(name, str(target), why)


def _open_regular(path, name: str, limit: int):
    try:
        fd = os.open(str(path), os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except IsADirectoryError:
        raise ParameterError(name, str(path), "is a folder; give a file") from None
    except OSError as exc:
        raise ParameterError(name, str(path), f"cannot be read ({exc.strerror or exc})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise ParameterError(name, str(path), f"is {_kind(st.st_mode)}; give a regular file")
    if st.st_size > limit:
        os.close(fd)
        raise ParameterError(name, str(path), f"is {st.st_size} bytes, more than the {limit} this reads")
    return fd, st


def read_bytes(path, name: str, limit: int = READ_LIMIT) -> bytes:
    """The whole of a regular file below ``limit`` bytes (else ParameterError naming ``name``)."""
    fd, _ = _open_regular(path, name, limit)
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ParameterError(name, str(path), f"is more than the {limit} bytes this reads")
    return data


def read_text(path, name: str, limit: int = TEXT_LIMIT) -> str:
    """A regular text file (UTF-8, a byte-order mark dropped)."""
    data = read_bytes(path, name, limit)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ParameterError(name, str(path), "is not UTF-8 text") from None


def check_regular(path, name: str, limit: int = READ_LIMIT) -> None:
    """Refuse, without reading it, a path that is not a regular file below ``limit`` bytes."""
    fd, _ = _open_regular(path, name, limit)
    os.close(fd)
