"""``docs/`` stays under 10 MB as ``du -s docs`` counts it (issue 28).

``du`` counts the blocks a file takes on disk, not its length: a 300-byte
``status.json`` takes a 4 KB block, and every folder takes its own. The test
sums ``st_blocks`` (512-byte units) over the files and folders of ``docs/``,
the Sphinx build folder ``docs/_build`` left out. The data behind the pages'
figures stays committed: large files are gzipped (``.jsonl.gz``, ``.json.gz``),
a study's many small run files folded into one gzipped JSON.
"""

from __future__ import annotations

import os
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"
LIMIT = 10 * 1024 * 1024  # bytes, as du -s counts them (10240 KiB)


def disk_usage(root: Path, skip: tuple[str, ...] = ("_build",)) -> int:
    """Bytes of the blocks ``root`` and its files and folders take (``du -s``).

    :param root: the folder.
    :param skip: folders directly in ``root`` left out, with all they hold.
    """
    total = os.lstat(root).st_blocks * 512
    for here, dirs, files in os.walk(root):
        if Path(here) == root:
            dirs[:] = [d for d in dirs if d not in skip]
        for name in dirs + files:
            total += os.lstat(os.path.join(here, name)).st_blocks * 512
    return total


def test_docs_is_under_10_mb():
    used = disk_usage(DOCS)
    assert used <= LIMIT, (
        f"docs/ takes {used / 1024:.0f} KiB on disk (du -s), over {LIMIT / 1024:.0f}: "
        "gzip large data files, fold small run files, re-encode figures"
    )


def test_disk_usage_counts_files_and_folders(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.txt").write_text("x")
    (tmp_path / "_build").mkdir()
    (tmp_path / "_build" / "big.bin").write_bytes(b"\0" * 100_000)
    used = disk_usage(tmp_path)
    blocks = [tmp_path, tmp_path / "a", tmp_path / "a" / "x.txt"]  # not _build/
    assert used == sum(os.lstat(p).st_blocks * 512 for p in blocks)
