"""Run records folded into one archive per study: ``records.tar.gz`` (``docs/`` under 10 MB).

A study under ``docs/results/`` keeps many run folders, each of small files
(``config.json``, ``status.json``, ``holdout.jsonl``, ``summary.md``...) that
no page shows and no script reads, but that hold the data behind the
study's figures. Each takes a disk block of its own; folded into one gzipped
tar beside the run folders, they take a tenth of that. A run folder keeps its
``best.json`` (the answer, which ``nao-walk evaluate`` and the study scripts
read by path), unless nothing reads it there (``fold --all``: the run
folders go whole into the archive); a policy's folder (``policy.json``) is
left whole.

The archive is deterministic (members sorted, no time stamps, owners or
modes of this machine), so the same records give the same bytes. Its members
are named relative to the folder holding it, so ``tar xzf records.tar.gz``
there (or ``python -m nao_walk_runs.folded unfold FOLDER``) puts every file
back in its run folder::

    python -m nao_walk_runs.folded fold docs/results/study/runs
    python -m nao_walk_runs.folded fold --all docs/results/rl-residual/runs
    python -m nao_walk_runs.folded unfold docs/results/study/runs
"""

from __future__ import annotations

import argparse
import gzip
import io
import tarfile
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePosixPath

from .atomic import atomic_write_bytes

#: The archive's name, in the folder whose run folders it holds.
ARCHIVE = "records.tar.gz"
#: What stays in a run folder: the answer, read by path.
KEPT = ("best.json",)


def write_folded(path: Path, files: Mapping[str, bytes]) -> None:
    """Write ``files`` (member name -> content) to a deterministic gzipped tar, atomically.

    :param path: the ``.tar.gz`` to (re)write.
    :param files: member names (relative POSIX paths) and their bytes.
    :raises ValueError: a member name is absolute or climbs out (``..``).
    """
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.PAX_FORMAT) as tar:
        for name in sorted(files):
            _check_name(name)
            info = tarfile.TarInfo(name)
            info.size, info.mode, info.mtime = len(files[name]), 0o644, 0
            tar.addfile(info, io.BytesIO(files[name]))
    atomic_write_bytes(Path(path), gzip.compress(buf.getvalue(), 9, mtime=0))


def read_folded(path: Path) -> dict[str, bytes]:
    """The members of a folded archive: name -> content (regular files only).

    :param path: a ``records.tar.gz``.
    :raises ValueError: a member name is absolute or climbs out (``..``).
    """
    out = {}
    with tarfile.open(path, mode="r:gz") as tar:
        for info in tar.getmembers():
            if info.isfile():
                _check_name(info.name)
                f = tar.extractfile(info)
                assert f is not None  # a regular file
                out[info.name] = f.read()
    return out


def _check_name(name: str) -> None:
    p = PurePosixPath(name)
    if p.is_absolute() or ".." in p.parts or not p.parts:
        raise ValueError(f"{name!r}: not a relative member name")


def run_folders(root: Path) -> list[Path]:
    """The run folders under ``root`` that fold: a ``best.json``, no policy (``policy.json``)."""
    root = Path(root)
    return sorted(
        p.parent
        for p in root.rglob("best.json")
        if not (p.parent / "policy.json").exists() and p.parent != root
    )


def fold(root: Path, keep: Sequence[str] = KEPT) -> dict[str, bytes]:
    """Fold every run folder's records under ``root`` into ``root/records.tar.gz``.

    Every file of a run folder but ``keep`` goes into the archive (merged with
    what it holds already) and is then deleted, and so is a folder left empty.

    :param root: the folder of the run folders (``docs/results/study/runs``).
    :param keep: the files that stay in each run folder (``()``: none, the folders go).
    :return: the archive's members after folding.
    """
    root = Path(root)
    archive = root / ARCHIVE
    members = read_folded(archive) if archive.exists() else {}
    moved = []
    runs = run_folders(root)
    for run in runs:
        for f in sorted(run.rglob("*")):
            if f.is_file() and not (f.parent == run and f.name in keep):
                members[f.relative_to(root).as_posix()] = f.read_bytes()
                moved.append(f)
    write_folded(archive, members)
    for f in moved:
        f.unlink()
    for run in runs:  # the emptied folders, deepest first, up to root
        for d in [*sorted(run.rglob("*"), reverse=True), run, *run.parents]:
            if d == root or root not in d.parents:
                break
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()
    return members


def unfold(root: Path) -> list[Path]:
    """Put the files of ``root/records.tar.gz`` back in their run folders (the archive stays).

    :param root: the folder holding the archive.
    :return: the files written.
    """
    root = Path(root)
    written = []
    for name, data in read_folded(root / ARCHIVE).items():
        dest = root / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(data)
        written.append(dest)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m nao_walk_runs.folded fold|unfold FOLDER...``."""
    p = argparse.ArgumentParser(prog="python -m nao_walk_runs.folded", description=__doc__)
    p.add_argument("action", choices=("fold", "unfold"))
    p.add_argument("folders", nargs="+", type=Path)
    p.add_argument("--all", action="store_true", help="fold best.json too (nothing reads it)")
    args = p.parse_args(argv)
    for root in args.folders:
        if args.action == "fold":
            n = len(fold(root, keep=() if args.all else KEPT))
            print(f"{root / ARCHIVE}: {n} files")
        else:
            print(f"{root}: {len(unfold(root))} files back")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
