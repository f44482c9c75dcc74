"""Labels out (core.label_export): TextGrid and .lab files that the label reader takes back,
and clear refusals."""

from __future__ import annotations

import pytest

from core import label_edits as le
from core.errors import UserError
from core.label_edits import PHONES, Tiers
from core.label_export import write_labels
from core.loaders import load_recording
from core.loaders.labelfiles import read_labels
from tests.paths import MOCHA


def test_a_textgrid_holds_both_tiers(tmp_path, hprc_recording):
    t = le.rename(Tiers.of(hprc_recording), PHONES, 3, "b")
    path = tmp_path / "edited.TextGrid"
    assert write_labels(path, t) == "TextGrid"
    back = read_labels(path)
    # the span after the last phone (to the signal's end) comes back as a pause
    spoken = [s for s in back.phones if s.label]
    assert [(s.label, s.start, s.end) for s in spoken] == [
        (s.label, s.start, s.end) for s in t.phones if s.label]
    assert [s.label for s in back.words if s.label] == [w.label for w in t.words]
    assert back.phones[3].label == "b"


def test_a_lab_file_holds_the_phones(tmp_path):
    rec = load_recording(MOCHA)
    t = le.insert_boundary(Tiers.of(rec), PHONES, 0.55, "z")
    path = tmp_path / "edited.lab"
    assert write_labels(path, t) == "lab"
    back = read_labels(path)
    assert [(s.label, s.start, s.end) for s in back.phones] == [
        (s.label, pytest.approx(s.start, abs=1e-6), pytest.approx(s.end, abs=1e-6))
        for s in t.phones]
    # the recording reads it as its labels
    again = load_recording(MOCHA, labels=path)
    assert [s.label for s in again.phones] == [s.label for s in t.phones]


def test_refusals_name_the_file(tmp_path, hprc_recording):
    t = Tiers.of(hprc_recording)
    with pytest.raises(UserError, match=r"edited\.txt: labels are written as a TextGrid"):
        write_labels(tmp_path / "edited.txt", t)
    with pytest.raises(UserError, match="does not exist"):
        write_labels(tmp_path / "nowhere" / "edited.TextGrid", t)
    assert not (tmp_path / "nowhere").exists()
