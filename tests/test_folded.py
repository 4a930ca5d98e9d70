"""nao_walk_runs.folded: run records folded into one deterministic ``records.tar.gz``."""

from __future__ import annotations

import gzip
import json
import tarfile
from pathlib import Path

import pytest

from nao_walk_runs import folded

DOCS_RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _tree(root: Path) -> dict[str, bytes]:
    files = {
        "a@full/seed0/best.json": b'{"normalized": [0.5]}\n',
        "a@full/seed0/config.json": b'{"seed": 0}\n',
        "a@full/seed0/holdout.jsonl": b'{"at": 1}\n{"at": 2}\n',
        "a@full/seed1/best.json": b'{"normalized": [0.25]}\n',
        "a@full/seed1/summary.md": b"# seed 1\n",
        "pol/best.json": b"{}\n",  # a policy's folder: left whole
        "pol/policy.json": b"{}\n",
        "pol/config.json": b"{}\n",
    }
    for name, data in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    return files


def test_fold_keeps_the_answers_and_policies_and_unfold_puts_the_rest_back(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    files = _tree(a)
    _tree(b)
    members = folded.fold(a)
    assert sorted(members) == [
        "a@full/seed0/config.json",
        "a@full/seed0/holdout.jsonl",
        "a@full/seed1/summary.md",
    ]
    left = sorted(p.relative_to(a).as_posix() for p in a.rglob("*") if p.is_file())
    assert left == [
        "a@full/seed0/best.json",
        "a@full/seed1/best.json",
        "pol/best.json",
        "pol/config.json",
        "pol/policy.json",
        folded.ARCHIVE,
    ]
    folded.fold(b)
    first = (a / folded.ARCHIVE).read_bytes()
    assert (b / folded.ARCHIVE).read_bytes() == first  # deterministic
    with tarfile.open(a / folded.ARCHIVE) as tar:  # plain tar: `tar xzf` restores it
        assert {(m.mtime, m.uid, m.uname) for m in tar.getmembers()} == {(0, 0, "")}
    assert gzip.decompress(first)  # one gzip stream
    assert folded.fold(a) == members and (a / folded.ARCHIVE).read_bytes() == first  # no-op
    folded.unfold(a)
    for name, data in files.items():
        assert (a / name).read_bytes() == data


def test_fold_merges_with_the_archive_and_refuses_bad_names(tmp_path):
    _tree(tmp_path)
    folded.fold(tmp_path)
    (tmp_path / "a@full" / "seed1" / "status.json").write_text('{"complete": true}\n')
    members = folded.fold(tmp_path)
    assert "a@full/seed0/config.json" in members and "a@full/seed1/status.json" in members
    with pytest.raises(ValueError, match="not a relative member name"):
        folded.write_folded(tmp_path / "x.tar.gz", {"../up.json": b""})


def test_main_folds_and_unfolds(tmp_path, capsys):
    _tree(tmp_path)
    assert folded.main(["fold", str(tmp_path)]) == 0
    assert not (tmp_path / "a@full" / "seed0" / "config.json").exists()
    assert folded.main(["unfold", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "a@full" / "seed0" / "config.json").read_text()) == {"seed": 0}
    out = capsys.readouterr().out
    assert "3 files" in out and "3 files back" in out


def test_the_committed_archives_hold_every_run_folder_s_records():
    """Each ``records.tar.gz`` of docs/results: its members' run folders keep their
    ``best.json`` beside it (or, folded ``--all``, in it), and every run folder left
    has its records in it."""
    archives = sorted(DOCS_RESULTS.rglob(folded.ARCHIVE))
    assert archives
    for archive in archives:
        root = archive.parent
        members = folded.read_folded(archive)
        runs = {str(Path(m).parent) for m in members}
        for run in runs:
            assert (root / run / "best.json").is_file() != (f"{run}/best.json" in members), run
            assert f"{run}/status.json" in members and f"{run}/config.json" in members
        on_disk = {p.relative_to(root).as_posix() for p in folded.run_folders(root)}
        assert on_disk <= runs, archive


def test_fold_all_folds_the_answers_too_and_drops_the_empty_folders(tmp_path):
    files = _tree(tmp_path)
    assert folded.main(["fold", "--all", str(tmp_path)]) == 0
    assert not (tmp_path / "a@full").exists() and (tmp_path / "pol" / "config.json").exists()
    members = folded.read_folded(tmp_path / folded.ARCHIVE)
    assert members == {k: v for k, v in files.items() if k.startswith("a@full/")}
    folded.unfold(tmp_path)
    for name, data in files.items():
        assert (tmp_path / name).read_bytes() == data


def test_gait_search_export_folds_the_gaits_v1_records_only(tmp_path, monkeypatch):
    """``experiments/gait_search.py report`` exports each run's files; into a folder of
    FOLDED_REPORTS (gaits-v1) all but best.json (unindented) go to ``<gait>/records.tar.gz``."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "experiments" / "gait_search.py"
    spec = importlib.util.spec_from_file_location("gait_search_export", path)
    gs = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gs)
    runs = tmp_path / "runs"
    for s in gs.SEEDS[:2]:
        d = runs / "default" / f"seed{s}"
        d.mkdir(parents=True)
        (d / "status.json").write_text('{"complete": true}\n')
        for f in ("config.json", "holdout.jsonl", "summary.md", "trials.jsonl"):
            (d / f).write_text(f"{f} {s}\n")
        (d / "best.json").write_text(json.dumps({"normalized": [0.5, s]}, indent=2) + "\n")
    loose, packed = tmp_path / "loose", tmp_path / "packed"
    monkeypatch.setattr(gs, "FOLDED_REPORTS", (packed.resolve(),))
    gs._export(runs, "default", loose)
    gs._export(runs, "default", packed)
    assert sorted(p.name for p in (loose / "default" / "seed1").iterdir()) == [
        "best.json", "config.json", "holdout.jsonl", "status.json", "summary.md"
    ]  # fmt: skip
    assert [p.name for p in (packed / "default" / "seed1").iterdir()] == ["best.json"]
    members = folded.read_folded(packed / "default" / folded.ARCHIVE)
    assert members["seed1/summary.md"] == b"summary.md 1\n" and len(members) == 8
    best = (packed / "default" / "seed1" / "best.json").read_text()
    assert best == '{"normalized": [0.5, 1]}\n'  # unindented, the same answer
    assert json.loads((loose / "default" / "seed1" / "best.json").read_text()) == json.loads(best)
