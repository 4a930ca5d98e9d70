"""Atomic file writes shared by every writer of nao-walk (run folders, comparisons, figures).

Every whole-file write goes to a temporary file in the destination's folder,
is fsynced, given the mode a plain ``open`` would give (0666 less the umask),
and moved into place with ``os.replace``, so a kill never leaves a partial
file. JSON-lines files are appended and flushed per record; :func:`read_jsonl`
tolerates a torn last line.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import RunError


def share_mode(tmp: str | Path) -> None:
    """Give a ``mkstemp`` file (0600) the mode a plain ``open`` would: 0666 less the umask.

    Run folders and videos are meant to be read by others.
    """
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file, fsync, ``os.replace``).

    :param path: destination.
    :param text: content.
    """
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, ``os.replace``).

    :param path: destination.
    :param data: content.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        share_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_json(path: Path, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON.

    :param path: destination.
    :param obj: JSON-serializable object.
    """
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False, allow_nan=False) + "\n")


def save_figure(fig: Any, path: Path) -> None:
    """Save a matplotlib figure atomically as PNG and close it.

    :param fig: the figure.
    :param path: the PNG to (re)write.
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, format="png")
        share_mode(tmp)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def read_jsonl(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """Read a JSON-lines file, tolerating a torn last line (a kill mid-write).

    :param path: the file (missing means empty).
    :return: ``(records, torn)``.
    :raises RunError: a corrupt line that is not the last one.
    """
    path = Path(path)
    if not path.exists():
        return [], False
    lines = path.read_text(encoding="utf-8").split("\n")
    out = []
    torn = False
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if k == len(lines) - 1:  # no newline after it: torn by a kill
                torn = True
                continue
            raise RunError(f"{path}: line {k + 1} is not valid JSON ({exc.msg})") from exc
    return out, torn
