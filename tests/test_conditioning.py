"""The session's zero-phase low-pass (core.conditioning): the filtered series, its place in
the session file, and fit and evaluate comparing with what it gives, saying so."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from scipy import signal

from cli.main import main
from core.conditioning import LowPass, data_text, filtered_recording, lowpass_series
from core.errors import FormatError
from core.session import Session
from tests.gui_support import mocha_recording
from tests.paths import DEMO_PRESET, HPRC, MOCHA, SESSIONS


def test_filtered_series_is_sosfiltfilt_of_each_run():
    rec = mocha_recording()
    x = rec.channels["LO"].copy()
    x[300:320] = np.nan           # a dropout
    x[500:505] = np.nan
    x[510] = np.nan               # frames 505..509: a run too short for the filter
    lp = LowPass(12, 4)
    y, short = lowpass_series(x, rec.rate, lp)
    sos = signal.butter(4, 12, output="sos", fs=rec.rate)
    assert np.allclose(y[:300], signal.sosfiltfilt(sos, x[:300]))
    assert np.allclose(y[320:500], signal.sosfiltfilt(sos, x[320:500]))
    assert np.allclose(y[511:], signal.sosfiltfilt(sos, x[511:]))
    assert np.isnan(y[300:320]).all() and np.isnan(y[[500, 504, 510]]).all()
    assert short == 1 and np.array_equal(y[505:510], x[505:510])
    # it smooths: the jagged trace's frame-to-frame steps shrink
    assert np.abs(np.diff(y[:300])).mean() < 0.5 * np.abs(np.diff(x[:300])).mean()


def test_filtered_recording_keeps_the_raw_and_says_what_it_left():
    rec = mocha_recording()
    lp = LowPass(15, 2)
    f = filtered_recording(rec, lp)
    assert f.lowpass == lp and f.raw is rec and rec.lowpass is None
    sos = signal.butter(2, 15, output="sos", fs=rec.rate)
    assert np.allclose(f.channels["LLP"], signal.sosfiltfilt(sos, rec.channels["LLP"]))
    assert np.allclose(f.sensors["LL"][:, 1], signal.sosfiltfilt(sos, rec.sensors["LL"][:, 1]))
    again = filtered_recording(f, LowPass(30, 2))  # from the raw, not filtered twice
    assert np.allclose(again.channels["LO"], filtered_recording(rec, LowPass(30, 2)).channels["LO"])
    back = filtered_recording(f, None)
    assert back.lowpass is None and back.channels["LO"] is rec.channels["LO"]
    gappy = filtered_recording(rec.masked(np.arange(rec.n_frames) % 7 != 0), lp)
    assert any("too short for the filter are left raw" in w for w in gappy.warnings)


@pytest.mark.parametrize("cutoff,order,words", [
    (0, 4, "positive number of Hz, not 0"),
    (-3, 4, "positive number of Hz, not -3"),
    (12, 0, "from 1 to 8, not 0"),
    (12, 9, "from 1 to 8, not 9"),
])
def test_bad_filters_are_refused(cutoff, order, words):
    with pytest.raises(ValueError, match=words):
        LowPass(cutoff, order)


def test_cutoff_at_nyquist_is_refused_naming_the_rate(hprc_recording):
    with pytest.raises(ValueError, match=r"cutoff 50 Hz .*Nyquist.*\(50 Hz at 100 Hz"):
        filtered_recording(hprc_recording, LowPass(50))
    filtered_recording(hprc_recording, LowPass(49))


def test_session_stores_the_filter_and_old_sessions_open_raw(tmp_path):
    old = Session.load(SESSIONS / "hprc.json")
    assert old.lowpass is None and "lowpass" not in old.to_json()
    recs, problems = old.load_recordings()
    assert not problems and recs[0].lowpass is None
    old.lowpass = LowPass(12, 4)
    old.save(tmp_path / "s.json")
    assert json.loads((tmp_path / "s.json").read_text())["lowpass"] == {"cutoff_hz": 12.0,
                                                                        "order": 4}
    back = Session.load(tmp_path / "s.json")
    assert back.lowpass == LowPass(12, 4)
    (rec,), problems = back.load_recordings()
    assert not problems and rec.lowpass == LowPass(12, 4)
    assert np.allclose(rec.channels["LO"], filtered_recording(recs[0], LowPass(12)).channels["LO"])
    data = json.loads((tmp_path / "s.json").read_text())
    data["lowpass"] = {"cutoff_hz": 12, "order": 11}
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(FormatError, match="bad.json: not a valid session: lowpass: the "
                                          "low-pass order .* not 11"):
        Session.load(tmp_path / "bad.json")


def _run(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    return code, buf.getvalue()


def _session_with(tmp_path, lowpass):
    s = Session.load(SESSIONS / "hprc.json")
    s.lowpass = lowpass
    return s.save(tmp_path / f"s{0 if lowpass is None else lowpass.cutoff_hz:g}.json")


def test_fit_uses_the_filtered_data_and_says_so(tmp_path):
    figures = {}
    for lp in (None, LowPass(8, 4)):
        code, out = _run(["fit", str(_session_with(tmp_path, lp)), "--max-iter", "2",
                          "--json"])
        assert code in (0, 1)
        data = json.loads(out)
        assert data["data"] == data_text(lp)
        figures[data["data"]] = data["before"]["recordings"][0]["channels"]["LO"]
    raw, filt = figures["raw"], figures["filtered 8 Hz, order 4"]
    assert raw["n"] == filt["n"] and raw["rmse_mm"] != pytest.approx(filt["rmse_mm"], abs=1e-3)
    code, out = _run(["fit", str(_session_with(tmp_path, LowPass(8, 4))), "--max-iter", "1"])
    assert out.splitlines()[0].endswith("(data filtered 8 Hz, order 4): "
                                        + out.splitlines()[0].split("): ", 1)[1])


def test_fit_refuses_a_filter_above_nyquist(tmp_path, capsys):
    path = _session_with(tmp_path, LowPass(60, 4))
    assert main(["fit", str(path)]) == 2
    err = capsys.readouterr().err
    assert "cutoff 60 Hz is not below the Nyquist frequency (50 Hz at 100 Hz" in err


def test_evaluate_lowpass(capsys):
    base = ["evaluate", "--preset", str(DEMO_PRESET), str(HPRC), str(MOCHA), "--channels", "LO"]
    code, raw = _run(base + ["--json"])
    code2, filt = _run(base + ["--lowpass", "12", "--json"])
    assert code == code2 == 0
    raw, filt = json.loads(raw), json.loads(filt)
    assert raw["data"] == "raw" and filt["data"] == "filtered 12 Hz, order 4"
    for r, f in zip(raw["recordings"], filt["recordings"], strict=True):
        assert r["channels"]["LO"]["n"] == f["channels"]["LO"]["n"]
        assert r["channels"]["LO"]["rmse_mm"] != f["channels"]["LO"]["rmse_mm"]
    code, text = _run(base + ["--lowpass", "12", "--order", "2"])
    assert text.splitlines()[0] == "data: filtered 12 Hz, order 2"
    capsys.readouterr()
    assert main(base + ["--lowpass", "60"]) == 2
    err = capsys.readouterr().err
    assert HPRC.name in err and "cutoff 60 Hz" in err and "100 Hz sampling" in err
    assert main(base + ["--lowpass", "12", "--order", "20"]) == 2
    assert "order must be a whole number from 1 to 8, not 20" in capsys.readouterr().err
    assert main(base + ["--order", "2"]) == 2
    assert "give --lowpass HZ" in capsys.readouterr().err


def test_evaluate_session_compares_the_sessions_filtered_data(tmp_path):
    """``evaluate --session`` of a filtered session compares the data the fit does, says so,
    and ``--lowpass`` takes the filter's place."""
    path = _session_with(tmp_path, LowPass(12, 4))
    session = Session.load(path)
    (ref,) = session.recordings
    base = ["evaluate", "--session", str(path), "--channels", "LO", "--json"]
    code, own = _run(base)
    code2, files = _run(["evaluate", "--preset", str(DEMO_PRESET), str(session.resolve(ref)),
                         "--channels", "LO", "--lowpass", "12", "--json"])
    code3, other = _run(base + ["--lowpass", "6"])
    assert code == code2 == code3 == 0
    own, files, other = json.loads(own), json.loads(files), json.loads(other)
    assert own["data"] == "filtered 12 Hz, order 4" and other["data"] == "filtered 6 Hz, order 4"
    lo = own["recordings"][0]["channels"]["LO"]
    assert lo["n"] == files["recordings"][0]["channels"]["LO"]["n"]
    assert lo["rmse_mm"] != other["recordings"][0]["channels"]["LO"]["rmse_mm"]
