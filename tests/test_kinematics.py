"""Velocity, acceleration, tangential velocity and gesture landmarks (core.kinematics) on the
bundled recordings, and the model's exact derivatives against fine finite differences."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core import kinematics, metrics, model, synthesis
from core.recording import Segment
from tests.recordings import tiled_recording


@pytest.fixture(scope="module")
def lo_kinematics(demo_preset, hprc_recording):
    return kinematics.model_kinematics(demo_preset, hprc_recording, "LO")


def _model_at(preset, rec, channel, times):
    """The drawn model curve (rest + F) at arbitrary times, by the drawing path."""
    rate = metrics.recording_rate(rec, preset)
    f = synthesis.trajectory(preset, rec.phones, times, channel, speech_rate=rate)
    return f + rec.rest[channel]


def _away_from_targets(preset, rec, channel, gap=1e-3):
    """Frames farther than ``gap`` s from every target time (F has a kink at a target)."""
    labels, start, end = synthesis.segment_arrays(rec.phones)
    p = preset.segment_params(labels, channel, metrics.recording_rate(rec, preset))
    t_i, _, _ = model.prepare(start, end, p, preset.variant)
    return np.min(np.abs(rec.times[:, None] - t_i[None, :]), axis=1) > gap


def test_velocity_keeps_gaps_and_differentiates_each_run(hprc_recording):
    t = hprc_recording.times
    x = hprc_recording.channels["LO"].copy()
    x[100:110] = np.nan  # a dropout
    x[150] = np.nan
    x[152] = np.nan       # frame 151 alone between two gaps
    v = kinematics.velocity(t, x)
    assert np.isnan(v[100:110]).all() and np.isnan(v[[150, 151, 152]]).all()
    assert np.allclose(v[:100], np.gradient(x[:100], t[:100]))
    assert np.allclose(v[110:150], np.gradient(x[110:150], t[110:150]))
    # inside a run, the central difference of the whole series
    full = np.gradient(hprc_recording.channels["LO"], t)
    assert np.allclose(v[1:99], full[1:99]) and not np.allclose(v[99], full[99])
    a = kinematics.acceleration(t, x)
    assert np.isnan(a[100:110]).all() and np.isnan(a[151])
    assert np.allclose(a[:100], np.gradient(np.gradient(x[:100], t[:100]), t[:100]))


def test_tangential_velocity_of_a_sensor(hprc_recording):
    rec = hprc_recording
    speed = kinematics.sensor_speed(rec, "LL")
    axes = [kinematics.velocity(rec.times, rec.sensors["LL"][:, k]) for k in range(3)]
    assert np.allclose(speed, np.sqrt(sum(v * v for v in axes)))
    assert all(np.all(speed >= np.abs(v) - 1e-12) for v in axes)
    assert speed.max() > 50  # the lower lip moves in this sentence
    with pytest.raises(KeyError, match="no sensor 'XX'"):
        kinematics.sensor_speed(rec, "XX")


def test_model_trajectory_is_the_drawn_one(demo_preset, hprc_recording, lo_kinematics):
    f, v, a = lo_kinematics
    assert np.allclose(f, metrics.predicted_channel(demo_preset, hprc_recording, "LO"),
                       atol=1e-12)
    assert np.abs(v).max() > 50 and np.isfinite(a).all()


def test_speaker_profile_scales_the_derivatives(demo_preset, hprc_recording, lo_kinematics):
    from core.preset import SpeakerChannel

    preset = demo_preset.copy()
    preset.speaker = {"LO": SpeakerChannel(offset_mm=1.5, gain=1.3)}
    f, v, a = kinematics.model_kinematics(preset, hprc_recording, "LO")
    assert np.allclose(f, metrics.predicted_channel(preset, hprc_recording, "LO"))
    assert np.allclose(v, 1.3 * lo_kinematics[1]) and np.allclose(a, 1.3 * lo_kinematics[2])


def test_model_velocity_is_exact_where_the_drawn_curve_is_not(demo_preset, hprc_recording,
                                                            lo_kinematics):
    rec = hprc_recording
    f, v, a = lo_kinematics
    t = rec.times
    ok = _away_from_targets(demo_preset, rec, "LO")
    h = 1e-6
    fine = (_model_at(demo_preset, rec, "LO", t + h) - _model_at(demo_preset, rec, "LO", t - h)
            ) / (2 * h)
    scale = np.abs(v).max()
    assert np.abs(v - fine)[ok].max() < 1e-5 * scale
    h = 1e-4
    fine_a = (_model_at(demo_preset, rec, "LO", t + h) - 2 * f
              + _model_at(demo_preset, rec, "LO", t - h)) / h ** 2
    assert np.abs(a - fine_a)[ok].max() < 1e-3 * np.abs(a[ok]).max()
    # differences of the curve drawn at the recording's 100 Hz miss the peaks
    drawn = np.gradient(f, t)
    assert np.abs(drawn - fine)[ok].max() > 0.05 * scale


def test_long_recording_in_windows_equals_one_piece(demo_preset, hprc_recording, monkeypatch):
    rec = tiled_recording(hprc_recording, 6)
    monkeypatch.setattr(kinematics, "WINDOW_FRAMES", rec.n_frames)
    whole = kinematics.model_kinematics(demo_preset, rec, "LO")
    monkeypatch.setattr(kinematics, "WINDOW_FRAMES", 512)
    windowed = kinematics.model_kinematics(demo_preset, rec, "LO")
    for w, o in zip(windowed, whole, strict=True):
        assert np.allclose(w, o, rtol=0, atol=1e-9 * max(1.0, np.abs(o).max()))


def _span(phone: Segment, pad: float = 0.15) -> tuple[float, float]:
    return phone.start - pad, phone.end + pad


def test_gesture_of_a_bilabial_closing(demo_preset, hprc_recording, lo_kinematics):
    rec = hprc_recording
    t, x = rec.times, rec.channels["LO"]
    b = next(p for p in rec.phones if p.label == "B")
    f, v_model, _ = lo_kinematics
    for pos, vel in ((x, kinematics.velocity(t, x)), (f, v_model)):
        g = kinematics.find_gesture(t, pos, vel, _span(b))
        marks = list(g.landmarks().values())
        assert g.missing == "" and None not in marks
        assert _span(b)[0] <= marks[0] < marks[1] < marks[2] < marks[3] < marks[4] <= _span(b)[1]
        # the lips close: the lip opening falls to its minimum at the constriction
        at = lambda s, pos=pos: np.interp(s, t, pos)  # noqa: E731
        assert at(g.max_constriction) < at(g.onset) and at(g.max_constriction) < at(g.offset)
        i = int(np.argmin(np.abs(t - g.peak_velocity)))
        assert g.peak_speed == pytest.approx(abs(vel[i]))
        # onset: where the speed reaches 20 % of the peak on the way up
        assert np.interp(g.onset, t, np.abs(vel)) == pytest.approx(0.2 * g.peak_speed,
                                                                   rel=0.3)
    higher = kinematics.find_gesture(t, x, kinematics.velocity(t, x), _span(b), share=0.5)
    lower = kinematics.find_gesture(t, x, kinematics.velocity(t, x), _span(b))
    assert lower.onset < higher.onset < higher.peak_velocity
    assert higher.offset < lower.offset


def test_landmark_not_crossed_is_missing(hprc_recording):
    t, x = hprc_recording.times, hprc_recording.channels["LO"]
    # the sentence starts moving right away: inside its first 0.2 s the speed is above
    # 20 % of the peak at the span's start
    v = kinematics.velocity(t, x)
    g = kinematics.find_gesture(t, x, v, (0.0, 0.2))
    assert g.onset is None and "no onset" in g.missing
    assert abs(v[0]) > 0.2 * g.peak_speed


def test_flat_span_reports_missing(demo_preset, hprc_recording):
    rest = dataclasses.replace(hprc_recording, phones=[Segment("sp", 0.0,
                                                               hprc_recording.end)])
    f, v, a = kinematics.model_kinematics(demo_preset, rest, "LO")
    assert np.all(v == 0) and np.all(a == 0)
    g = kinematics.find_gesture(rest.times, f, v, (0.5, 1.5))
    assert all(m is None for m in g.landmarks().values()) and g.peak_speed is None
    assert "no movement" in g.missing
    with pytest.raises(ValueError, match="share"):
        kinematics.find_gesture(rest.times, f, v, (0.5, 1.5), share=1.5)
