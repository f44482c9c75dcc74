"""Sessions reference recordings wherever the user can read them: relative to the session's
folder where that works (``study/sessions/`` beside ``study/ema/``), absolute otherwise."""

from __future__ import annotations

import json
import shutil

from core.session import Session
from core.session_paths import stored_path
from tests.paths import HPRC, MOCHA


def _study(root):
    """``root/study/ema`` with copies of the HPRC and MOCHA sentences (and MOCHA's labels),
    and ``root/study/sessions/s.json`` referencing both."""
    ema = root / "study" / "ema"
    ema.mkdir(parents=True)
    for f in (HPRC, MOCHA, MOCHA.with_suffix(".lab")):
        shutil.copy(f, ema / f.name)
    s = Session.new()
    s.path = root / "study" / "sessions" / "s.json"
    s.add_recording(ema / HPRC.name)
    s.add_recording(ema / MOCHA.name)
    s.save()
    return ema, s.path


def test_a_session_beside_its_recordings_folder_stores_and_opens_them(tmp_path):
    ema, path = _study(tmp_path)
    raw = json.loads(path.read_text())
    assert [r["path"] for r in raw["recordings"]] == [f"../ema/{HPRC.name}",
                                                      f"../ema/{MOCHA.name}"]
    before = sorted(p.name for p in ema.iterdir())
    recs, problems = Session.load(path).load_recordings()
    assert problems == [] and [r.path for r in recs] == [ema / HPRC.name, ema / MOCHA.name]
    assert recs[0].phones and recs[1].phones
    assert sorted(p.name for p in ema.iterdir()) == before  # nothing written beside them


def test_the_study_folder_moves_whole_and_a_changed_recording_is_flagged(tmp_path):
    _study(tmp_path)
    moved = tmp_path / "elsewhere" / "study"
    moved.parent.mkdir()
    (tmp_path / "study").rename(moved)
    s = Session.load(moved / "sessions" / "s.json")
    recs, problems = s.load_recordings()
    assert problems == [] and len(recs) == 2
    with open(moved / "ema" / MOCHA.name, "a") as fh:
        fh.write("\n")
    recs, problems = Session.load(moved / "sessions" / "s.json").load_recordings()
    assert len(recs) == 1 and len(problems) == 1
    assert MOCHA.name in problems[0] and "changed" in problems[0]


def test_saving_elsewhere_rewrites_the_paths_up_and_across(tmp_path):
    ema, path = _study(tmp_path)
    s = Session.load(path)
    s.save(tmp_path / "study" / "results" / "2026" / "s.json")
    raw = json.loads((tmp_path / "study" / "results" / "2026" / "s.json").read_text())
    assert raw["recordings"][0]["path"] == f"../../ema/{HPRC.name}"
    recs, problems = Session.load(tmp_path / "study" / "results" / "2026" / "s.json"
                                  ).load_recordings()
    assert problems == [] and len(recs) == 2


def test_a_recording_with_only_the_root_in_common_is_stored_absolute(tmp_path):
    assert stored_path("/srv/ema/F01.mat", "/home/me/sessions") == "/srv/ema/F01.mat"
    assert stored_path("/srv/ema/F01.mat", "/srv/sessions") == "../ema/F01.mat"
    assert stored_path(tmp_path / "a" / "b.mat", tmp_path / "c") == "../a/b.mat"
    # the bundled recording from a session in the temporary folder: stored either way (as
    # the two folders lie here), it is found again
    s = Session.new()
    s.path = tmp_path / "s.json"
    s.add_recording(HPRC)
    s.save()
    stored = json.loads(s.path.read_text())["recordings"][0]["path"]
    assert stored == stored_path(HPRC, tmp_path)
    recs, problems = Session.load(s.path).load_recordings()
    assert problems == [] and recs[0].path == HPRC


# -- relink: the data moved -----------------------------------------------------------------
def _moved_study(tmp_path):
    """The study of :func:`_study` with its ``ema`` folder moved to ``elsewhere/data/ema``."""
    ema, path = _study(tmp_path)
    moved = tmp_path / "elsewhere" / "data" / "ema"
    moved.parent.mkdir(parents=True)
    shutil.move(ema, moved)
    return moved, path


def test_relink_finds_moved_recordings_by_name_and_checksum(tmp_path):
    from core.relink import missing, relinked

    moved, path = _moved_study(tmp_path)
    s = Session.load(path)
    assert [r.name for r in missing(s)] == [HPRC.name, MOCHA.name]
    (moved.parent / "decoy").mkdir()  # a file of the same name, another content: not taken
    shutil.copy(MOCHA, moved.parent / "decoy" / HPRC.name)
    refs, problems = relinked(s, tmp_path / "elsewhere")
    assert problems == []
    assert [(r.id, r.path) for r in refs] == [
        (HPRC.name, f"../../elsewhere/data/ema/{HPRC.name}"),
        (MOCHA.name, f"../../elsewhere/data/ema/{MOCHA.name}")]
    assert [r.sha256 for r in refs] == [r.sha256 for r in s.recordings]
    assert s.recordings[0].path == f"../ema/{HPRC.name}"  # nothing changed in the session
    s.recordings = refs
    assert missing(s) == [] and s.load_all()[1] == []


def test_relink_names_what_it_does_not_find_and_keeps_the_rest(tmp_path):
    from core.relink import relinked

    moved, path = _moved_study(tmp_path)
    (moved / MOCHA.name).write_bytes(HPRC.read_bytes())  # changed: the checksum differs
    s = Session.load(path)
    refs, problems = relinked(s, moved.parent)
    assert [r.name for r in refs] == [HPRC.name]
    assert len(problems) == 1 and MOCHA.name in problems[0] and "checksum" in problems[0]
    refs, problems = relinked(s, tmp_path / "study")  # nothing there any more
    assert refs == [] and [p.split(":")[0] for p in problems] == [HPRC.name, MOCHA.name]
    assert all("not found under" in p for p in problems)


def test_find_again_without_a_checksum_takes_only_a_single_file_of_the_name(tmp_path):
    from core.session_paths import find_again

    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
        shutil.copy(MOCHA, tmp_path / sub / MOCHA.name)
    shutil.copy(MOCHA.with_suffix(".lab"), tmp_path / "b" / "fsew0_001.lab")
    found, problems = find_again([("m", f"old/{MOCHA.name}", None, None)], tmp_path)
    assert found == {} and "to tell apart" in problems[0]
    found, problems = find_again([("m", f"old/{MOCHA.name}", None, "old/fsew0_001.lab")],
                                 tmp_path / "b")
    assert problems == [] and found["m"].path == tmp_path / "b" / MOCHA.name
    assert found["m"].labels == tmp_path / "b" / "fsew0_001.lab"


def test_relink_and_a_folder_listing_stop_when_their_progress_asks(tmp_path):
    """The search under a folder (Relink) and the listing of a folder (Add Folder) ask their
    progress at each folder and before each checksum, and stop when it says so; asked to go
    on, they are seen to be asked."""
    import pytest

    from core.corpus import expand
    from core.errors import Cancelled
    from core.relink import relinked

    moved, path = _moved_study(tmp_path)
    s = Session.load(path)
    asked = []

    def go_on(done, total):
        asked.append((done, total))
        return False

    refs, problems = relinked(s, tmp_path / "elsewhere", go_on)
    assert len(refs) == 2 and not problems and len(asked) >= 4  # folders and checksums
    for stop_at in (1, len(asked)):  # the first folder, the last checksum
        calls = []

        def stop(done, total, calls=calls, stop_at=stop_at):
            calls.append(1)
            return len(calls) >= stop_at

        with pytest.raises(Cancelled):
            relinked(s, tmp_path / "elsewhere", stop)
    found = []
    assert len(expand(moved, progress=lambda d, t: found.append((d, t)) or False).sources) == 2
    assert found and all(t == 0 for _, t in found)
    with pytest.raises(Cancelled):
        expand(moved, progress=lambda d, t: True)
