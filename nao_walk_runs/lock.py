"""One writer per run or comparison folder: an OS file lock freed when its holder dies.

The holder takes ``fcntl.flock(LOCK_EX | LOCK_NB)`` on ``FOLDER/.lock`` and
writes its pid there. The kernel frees the lock when the process ends, even by
``kill -9``, so a stale lock file never blocks a resume. A second writer gets
:class:`FolderLocked`, naming the holder's pid, before it writes anything.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from .errors import RunError

LOCK = ".lock"


class FolderLocked(RunError):
    """The folder is held by another live process."""


class FolderLock:
    """Hold ``folder/.lock`` until :meth:`release` (or process exit).

    :param folder: an existing folder.
    :raises FolderLocked: another process holds it.
    """

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / LOCK
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                pid = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "?"
            finally:
                os.close(fd)
            raise FolderLocked(
                f"{Path(folder)} is being written by another nao-walk process (pid {pid}); "
                "wait for it to end or stop it first"
            ) from None
        os.set_inheritable(fd, False)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        self._fd: int | None = fd

    def release(self) -> None:
        """Free the lock (idempotent); the lock file stays, empty of meaning."""
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
