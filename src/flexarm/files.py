"""The one way flexarm writes a file: atomically, so that a reader never sees half of it.

The content goes into a temporary file beside the target, named ``.flexarm-tmp-<name>.<random>``
followed by the target's suffix (so writers that pick a format from the name still work, and a
leftover is recognisable), which then replaces the target in one ``os.replace``. The temporary is
removed on any failure, and on SIGTERM while a write is under way.
"""

from __future__ import annotations

import os
import signal
import tempfile
import threading
from typing import Callable, Sequence

from flexarm.errors import OptionError

__all__ = ["atomic_write", "check_writable", "TEMPORARY_PREFIX"]

TEMPORARY_PREFIX = ".flexarm-tmp-"
_LIVE: set[str] = set()          # temporaries being written now
_previous_sigterm = None


def check_writable(path, option: str = "path", suffixes: Sequence[str] = ()) -> str:
    """The folder of ``path`` if a file can be written there (OptionError naming ``option``)."""
    name = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(name))
    if not os.path.isdir(folder):
        raise OptionError(option, name, f"expected a file in an existing folder ({folder} does not exist)")
    if os.path.isdir(name):
        raise OptionError(option, name, "expected a file name, not a folder")
    if suffixes and not name.lower().endswith(tuple(suffixes)):
        raise OptionError(option, name, f"expected a name ending in {' or '.join(suffixes)}")
    if not os.access(folder, os.W_OK) or (os.path.exists(name) and not os.access(name, os.W_OK)):
        raise OptionError(option, name, "expected a file this user can write")
    return folder


def atomic_write(path, write: Callable[[str], None], option: str = "path",
                 suffixes: Sequence[str] = ()) -> None:
    """Write ``path`` through ``write(temporary_path)``, then move it into place.

    Raises OptionError naming ``option`` when the place cannot be written (before or while
    writing); the target is then untouched."""
    name = os.fspath(path)
    folder = check_writable(name, option, suffixes)
    _remove_on_sigterm()
    suffix = os.path.splitext(name)[1]
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{TEMPORARY_PREFIX}{os.path.basename(name)}.",
                                   suffix=suffix, dir=folder)
    except OSError as exc:
        raise OptionError(option, name, f"cannot write there ({exc.strerror or exc})") from None
    os.close(fd)
    _LIVE.add(tmp)
    try:
        write(tmp)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)      # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, name)
    except OSError as exc:
        raise OptionError(option, name, f"cannot write the file ({exc.strerror or exc})") from None
    finally:
        _LIVE.discard(tmp)
        if os.path.exists(tmp):
            os.unlink(tmp)


def _remove_on_sigterm() -> None:
    """Install (once, from the main thread) a SIGTERM handler that removes live temporaries and
    then does what the previous handler did."""
    global _previous_sigterm
    if _previous_sigterm is not None or threading.current_thread() is not threading.main_thread():
        return
    _previous_sigterm = signal.getsignal(signal.SIGTERM)

    def handler(signum, frame):
        for tmp in list(_LIVE):
            try:
                os.unlink(tmp)
            except OSError:
                pass
        previous = _previous_sigterm
        if callable(previous):
            previous(signum, frame)
        else:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGTERM)

    signal.signal(signal.SIGTERM, handler)
