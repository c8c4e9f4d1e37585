"""Output folders published as one set (staging, journal, manifest), temporaries, umask, export --force."""

from __future__ import annotations

import json
import os
import stat

import pytest

from recalage.errors import InputError
from recalage.io import outputs as O
from recalage.io.outputs import MANIFEST, OutputSet, check_outputs, read_manifest
from recalage.study import export_example


def _publish(d, files: dict, **kw):
    with OutputSet(d) as o:
        for n, text in files.items():
            (o.staging / n).write_text(text)
        return o.publish(**kw)


def _names(d):
    return sorted(p.name for p in d.iterdir())


def test_a_set_replaces_the_last_one_and_keeps_the_users_files(tmp_path):
    d = tmp_path / "out"
    _publish(d, {"a.txt": "1", "b.txt": "1"})
    assert check_outputs(d) == ("complete", [])
    (d / "notes.txt").write_text("mine")
    _publish(d, {"a.txt": "2"})
    assert _names(d) == [".recalage", "a.txt", "notes.txt", MANIFEST]  # b.txt: stale, removed
    assert (d / "a.txt").read_text() == "2" and (d / "notes.txt").read_text() == "mine"
    assert set(read_manifest(d)["files"]) == {"a.txt"}
    _publish(d, {"b.txt": "3"})
    (d / "b.txt").write_text("edited by the user")
    _publish(d, {"a.txt": "4"})
    assert (d / "b.txt").read_text() == "edited by the user"  # changed since recalage wrote it: kept
    assert [p.name for p in (d / ".recalage").iterdir()] == ["lock"]


def test_files_get_the_users_umask(tmp_path):
    old = os.umask(0o022)
    try:
        d = tmp_path / "out"
        with OutputSet(d) as o:
            from recalage.io.atomic import write_text

            write_text(o.staging / "r.txt", "x")
            o.publish()
    finally:
        os.umask(old)
    assert stat.S_IMODE((d / "r.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((d / MANIFEST).stat().st_mode) == 0o644


def test_a_kill_before_the_commit_point_leaves_the_previous_set(tmp_path):
    d = tmp_path / "out"
    _publish(d, {"a.txt": "old", "b.txt": "old"})
    before = read_manifest(d)

    def killed():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _publish(d, {"a.txt": "new"}, before_commit=killed)
    assert check_outputs(d) == ("complete", []) and read_manifest(d) == before
    assert (d / "a.txt").read_text() == "old"


def test_a_kill_after_the_commit_point_is_completed_on_the_next_start(tmp_path, monkeypatch):
    d = tmp_path / "out"
    _publish(d, {"a.txt": "old", "b.txt": "old", "c.txt": "old"})
    real = os.replace
    calls = []

    def dies_after_one_move(src, dst):
        if "staging-" in str(src):
            calls.append(dst)
            if len(calls) == 2:
                raise KeyboardInterrupt  # as SIGKILL between two renames
        return real(src, dst)

    monkeypatch.setattr(O.os, "replace", dies_after_one_move)
    with pytest.raises(KeyboardInterrupt):
        _publish(d, {"a.txt": "new", "b.txt": "new"})
    monkeypatch.setattr(O.os, "replace", real)
    assert check_outputs(d)[0] == "publishing"
    with OutputSet(d):  # the next start rolls forward
        pass
    assert check_outputs(d) == ("complete", [])
    assert {n: (d / n).read_text() for n in read_manifest(d)["files"]} == {"a.txt": "new", "b.txt": "new"}
    assert not (d / "c.txt").exists()


def test_leftover_temporaries_are_removed_and_hidden_user_files_kept(tmp_path):
    d = tmp_path / "out"
    _publish(d, {"sensors.png": "x"})
    for n in (".sensors.png.k2j_x9ab.png", ".result.json.recalage-0123abcd.json", ".mine", ".config.abcdefgh"):
        (d / n).write_text("")
    (d / ".recalage" / "staging-deadbeef").mkdir()
    (d / ".recalage" / "staging-deadbeef" / "result.json").write_text("{}")
    (d / ".recalage" / ".checkpoint.npz.recalage-0123abcd.npz").write_text("")
    with OutputSet(d):
        pass
    assert _names(d) == [".config.abcdefgh", ".mine", ".recalage", MANIFEST, "sensors.png"]
    assert [p.name for p in (d / ".recalage").iterdir()] == ["lock"]


def test_one_run_at_a_time_and_a_file_is_not_a_folder(tmp_path):
    with OutputSet(tmp_path / "out"):
        with pytest.raises(InputError, match="another recalage run"):
            OutputSet(tmp_path / "out").open()
    (tmp_path / "f").write_text("")
    with pytest.raises(InputError, match="existing file"):
        OutputSet(tmp_path / "f").open()


def test_check_outputs_names_a_changed_file(tmp_path):
    d = tmp_path / "out"
    _publish(d, {"a.txt": "1"})
    (d / "a.txt").write_text("2")
    assert check_outputs(d) == ("incomplete", ["a.txt: checksum differs"])
    m = json.loads((d / MANIFEST).read_text())
    assert m["files"]["a.txt"]["bytes"] == 1


def test_example_export_refuses_to_overwrite_without_force(tmp_path):
    export_example("beam", tmp_path)
    (tmp_path / "study.toml").write_text("# edited")
    with pytest.raises(InputError, match="--force"):
        export_example("beam", tmp_path)
    assert (tmp_path / "study.toml").read_text() == "# edited"
    export_example("beam", tmp_path, force=True)
    assert "[model]" in (tmp_path / "study.toml").read_text()
