"""Tokens of a phoneme or a sequence across the demo session's recordings (core.tokens)."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import UserError
from core.metrics import predicted_channel
from core.session import Session
from core.tokens import TokenSet, band, check_query, find_tokens, session_phonemes
from tests.paths import SESSIONS
from tests.recordings import italian_preset


@pytest.fixture(scope="module")
def demo():
    """The demo session and its recordings as ``(id, recording)`` pairs."""
    session = Session.load(SESSIONS / "demo.json")
    pairs, problems = session.load_all()
    assert not problems, problems
    return session, [(ref.id, rec) for ref, rec in pairs]


def _raw_phones(pairs, labels):
    """(recording id, start) of every phone whose raw label is one of ``labels``."""
    return [(rid, s.start) for rid, rec in pairs for s in rec.phones if s.label in labels]


def test_tokens_of_a_phoneme_are_every_phone_read_as_it(demo):
    session, pairs = demo
    tokens = find_tokens(session.preset, pairs, "B")
    # HPRC labels it B, the EMU bundle b: both read as the preset's B
    assert [(t.recording, t.central.start) for t in tokens] == _raw_phones(pairs, {"B", "b"})
    assert len({t.recording for t in tokens}) == 2
    for t in tokens:
        rec = pairs[t.index][1]
        assert rec.phones[t.first] == t.central
        assert t.duration == pytest.approx(t.central.end - t.central.start)


def test_a_preset_keyed_by_other_symbols_finds_the_same_tokens(demo):
    session, pairs = demo
    italian = italian_preset(session.preset)  # keys p, b, a, ...; no label groups
    ours = find_tokens(session.preset, pairs, "P")
    theirs = find_tokens(italian, pairs, "p")
    assert ours and [t.central for t in theirs] == [t.central for t in ours]


def test_a_sequence_matches_consecutive_phones_and_centres_on_its_middle(demo):
    session, pairs = demo
    tokens = find_tokens(session.preset, pairs, "AH B AY")
    assert [t.recording for t in tokens] == ["dfgspp_mo1_prosody_0020_bndl.json"]
    (t,) = tokens
    assert [s.label for s in t.phones] == ["6", "b", "aI"]
    assert t.central.label == "b" and t.start == t.phones[0].start and t.end == t.phones[2].end
    two = find_tokens(session.preset, pairs, ["AH", "B"])
    assert {tk.central.label for tk in two} == {"AH0", "6"}  # the one before the middle
    assert len(two) == 2


def test_an_unknown_phoneme_is_named_with_the_sessions_phonemes(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    with pytest.raises(UserError) as exc:
        check_query(session.preset, recs, "AA BX")
    msg = str(exc.value)
    assert "'BX'" in msg and "did you mean" in msg
    assert all(p in msg for p in session_phonemes(session.preset, recs))
    with pytest.raises(UserError, match="no phoneme given"):
        check_query(session.preset, recs, "  ")
    assert check_query(session.preset, recs, "b") == ("B",)


def test_data_on_the_common_axis_and_their_band(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "AH")
    ts = TokenSet(tokens, recs, align="centre", before=0.3, after=0.2)
    assert ts.step == pytest.approx(1 / 500)  # the finest rate among the tokens' recordings
    c = ts.curves(session.preset, "LO")
    zero = int(np.argmin(np.abs(c.times)))
    assert c.times[0] == pytest.approx(-0.3) and c.times[-1] == pytest.approx(0.2)
    for i, t in enumerate(tokens):
        rec = recs[t.index]
        want = np.interp(t.central.mid, rec.times, rec.channels["LO"])
        assert c.data[i, zero] == pytest.approx(want)
    # the first HPRC token lies 0.24 s into the recording: nothing before it
    first = tokens[0]
    assert first.central.mid - 0.3 < recs[first.index].t0
    assert np.isnan(c.data[0, 0]) and c.data_band.count[0] < len(tokens)
    assert c.data_band.count[zero] == len(tokens)
    with np.errstate(all="ignore"):
        assert np.allclose(c.data_band.mean, np.nanmean(c.data, axis=0), equal_nan=True)
        sd = np.nanstd(c.data, axis=0, ddof=1)
    assert np.allclose(c.data_band.sd[c.data_band.count > 1], sd[c.data_band.count > 1])


def test_start_alignment_puts_the_phone_start_at_zero(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "N")
    ts = TokenSet(tokens, recs, align="start", before=0.1, after=0.1)
    zero = int(np.argmin(np.abs(ts.times)))
    data = ts.data("LO")
    for i, t in enumerate(tokens):
        rec = recs[t.index]
        assert data[i, zero] == pytest.approx(np.interp(t.central.start, rec.times,
                                                        rec.channels["LO"]))


def test_the_model_follows_the_preset_and_the_data_do_not(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "B")
    ts = TokenSet(tokens, recs)
    before = ts.curves(session.preset, "LO")
    on_frames = 0
    for i, t in enumerate(tokens):  # the model is what the main plots draw, at these times
        rec = recs[t.index]
        full = predicted_channel(session.preset, rec, "LO")
        at = t.central.mid + ts.times
        frame = np.round((at - rec.t0) * rec.rate)
        hit = (np.abs((at - rec.t0) * rec.rate - frame) < 1e-6) & (frame >= 0) & (
            frame < rec.n_frames)
        on_frames += int(hit.sum())
        assert before.model[i, hit] == pytest.approx(full[frame[hit].astype(int)])
        between = np.interp(at, rec.times, full, left=np.nan, right=np.nan)
        assert np.nanmax(np.abs(before.model[i] - between)) < 0.5  # 10 ms frames at most
    assert on_frames > 50
    moved = session.preset.copy()
    moved.set("B", "LO", "T", session.preset.params("B", "LO")["T"] + 4.0)
    after = ts.curves(moved, "LO")
    zero = int(np.argmin(np.abs(ts.times)))
    assert np.all(after.model[:, zero] - before.model[:, zero] > 0.5)
    assert np.array_equal(after.data, before.data, equal_nan=True)


@pytest.mark.parametrize("phoneme, channel", [("B", "LO"), ("AH", "JO")])
def test_the_model_is_linear_in_a_target(demo, phoneme, channel):
    session, pairs = demo
    recs = [r for _, r in pairs]
    ts = TokenSet(find_tokens(session.preset, pairs, phoneme), recs, from_rest=True)
    base, change = ts.target_response(session.preset, phoneme, channel)
    assert np.allclose(base, ts.model(session.preset, channel), equal_nan=True)
    assert np.nanmax(np.abs(change)) > 0.1
    for d in (-3.0, 2.5):
        moved = session.preset.copy()
        moved.set(phoneme, channel, "T", session.preset.params(phoneme, channel)["T"] + d)
        assert np.allclose(base + d * change, ts.model(moved, channel), atol=1e-9,
                           equal_nan=True)


def test_curves_from_rest_share_one_zero(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "B")
    plain = TokenSet(tokens, recs).curves(session.preset, "LO")
    rel = TokenSet(tokens, recs, from_rest=True).curves(session.preset, "LO")
    for i, t in enumerate(tokens):
        rest = recs[t.index].rest["LO"]
        assert rel.data[i] == pytest.approx(plain.data[i] - rest, nan_ok=True)
        assert rel.model[i] == pytest.approx(plain.model[i] - rest, nan_ok=True)
    assert len({recs[t.index].rest["LO"] for t in tokens}) == 2  # two speakers, two rests


def test_a_channel_a_recording_lacks_counts_no_token_there(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "B")
    lacking = [i for i, t in enumerate(tokens) if "LW" not in recs[t.index].channels]
    assert lacking  # the EMU bundle has no LW
    c = TokenSet(tokens, recs).curves(session.preset, "LW")
    assert np.all(np.isnan(c.data[lacking])) and np.all(np.isnan(c.model[lacking]))
    assert c.data_band.count.max() == len(tokens) - len(lacking)


def test_landmark_alignment_puts_each_gesture_landmark_at_zero(demo):
    from core.kinematics import find_gesture, velocity
    from core.tokens import gesture_span

    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "AH")
    ts = TokenSet(tokens, recs, align="max_constriction", share=0.2)
    anchors = ts.anchors("LO")
    for t, a in zip(tokens, anchors, strict=True):
        rec = recs[t.index]
        x = rec.channels["LO"]
        g = find_gesture(rec.times, x, velocity(rec.times, x), gesture_span(t, rec), 0.2)
        assert (np.isnan(a) and g.max_constriction is None) or a == g.max_constriction
    found = int(np.isfinite(anchors).sum())
    assert 0 < found
    data = ts.data("LO")
    zero = int(np.argmin(np.abs(ts.times)))
    assert np.isfinite(data[:, zero]).sum() == found  # a token without it is left out
    assert not np.array_equal(anchors, TokenSet(tokens, recs, align="centre").anchors("LO"))


def test_band_of_no_tokens_is_empty():
    b = band(np.zeros((0, 5)))
    assert b.count.tolist() == [0] * 5 and np.all(np.isnan(b.mean)) and np.all(np.isnan(b.sd))


def test_bad_window_and_alignment_are_refused(demo):
    session, pairs = demo
    recs = [r for _, r in pairs]
    tokens = find_tokens(session.preset, pairs, "B")
    with pytest.raises(UserError, match="alignment"):
        TokenSet(tokens, recs, align="middle")
    with pytest.raises(UserError, match="before"):
        TokenSet(tokens, recs, before=-1)
