"""Errors in mm: one definition for the GUI, fit and evaluate."""

from __future__ import annotations

import math

import numpy as np

from core import metrics, synthesis
from core.metrics import ErrorStats, channel_errors, recording_errors


def test_channel_errors_known_values():
    e = channel_errors(np.array([0.0, 1.0, 2.0, 3.0]), np.array([1.0, 1.0, 0.0, 3.0]))
    assert e.n == 4
    assert math.isclose(e.mae_mm, 0.75)
    assert math.isclose(e.rmse_mm, math.sqrt(5.0 / 4.0))


def test_nan_samples_are_left_out_and_empty_gives_nan():
    e = channel_errors(np.array([np.nan, 1.0, 2.0]), np.array([5.0, 2.0, np.nan]))
    assert e.n == 1 and e.mae_mm == 1.0 and e.rmse_mm == 1.0
    empty = channel_errors(np.array([np.nan]), np.array([0.0]))
    assert empty.n == 0 and math.isnan(empty.rmse_mm) and math.isnan(empty.mae_mm)
    assert empty.to_json() == {"rmse_mm": None, "mae_mm": None, "n": 0}
    assert ErrorStats.from_json(e.to_json()) == e


def test_recording_errors_are_model_plus_rest_against_the_channel(demo_preset, hprc_recording):
    rec = hprc_recording
    errs = recording_errors(demo_preset, rec, ["LO", "ULP"])
    assert set(errs) == {"LO", "ULP"}
    f = synthesis.trajectory(demo_preset, rec.phones, rec.times, "LO",
                             speech_rate=metrics.recording_rate(rec, demo_preset))
    d = f + rec.rest["LO"] - rec.channels["LO"]
    assert errs["LO"].n == 262
    assert math.isclose(errs["LO"].mae_mm, float(np.mean(np.abs(d))), rel_tol=1e-12)
    # the hand-made seed is in the right range but far from the 0.3 mm of a fit
    assert 1.0 < errs["LO"].mae_mm < 6.0


def test_a_missing_channel_gives_no_samples(demo_preset, hprc_recording):
    from dataclasses import replace

    rec = replace(hprc_recording, channels={"LO": hprc_recording.channels["LO"]})
    assert recording_errors(demo_preset, rec, ["LW"])["LW"].n == 0
