"""The samples of many recordings kept while the model's inputs for them stay the same
(core.samples_cache), and the window's error tables computing only what changed."""

from __future__ import annotations

import gc

import numpy as np

from core.metrics import channel_samples
from core.samples_cache import SamplesCache
from tests.gui_support import demo_preset, hprc_recording, mocha_recording


def _same(a, b) -> bool:
    return (a is None and b is None) or (
        np.array_equal(a.observed, b.observed, equal_nan=True)
        and np.array_equal(a.predicted, b.predicted) and a.rest == b.rest)


def test_kept_samples_are_those_computed_and_only_a_change_read_computes_again():
    preset = demo_preset()
    hprc, mocha = hprc_recording(), mocha_recording()
    cache = SamplesCache()
    for rec in (hprc, mocha):
        for ch in ("LO", "JO"):
            assert _same(cache.samples(preset, rec, ch), channel_samples(preset, rec, ch))
    assert cache.computed == 4
    cache.samples(preset, hprc, "LO")
    assert cache.computed == 4  # kept
    # a phoneme HPRC has and MOCHA has not: only HPRC's LO is computed again
    only_hprc = sorted({preset.name_of(s.label) for s in hprc.phones}
                       - {preset.name_of(s.label) for s in mocha.phones})
    assert only_hprc
    preset.set(only_hprc[0], "LO", "T", preset.params(only_hprc[0], "LO")["T"] + 3.0)
    for rec in (hprc, mocha):
        for ch in ("LO", "JO"):
            assert _same(cache.samples(preset, rec, ch), channel_samples(preset, rec, ch))
    assert cache.computed == 5
    # the variant reads every recording anew, and so does a recording replaced
    preset.variant = "printed" if preset.variant != "printed" else "monotone"
    cache.samples(preset, mocha, "LO")
    assert cache.computed == 6
    moved = hprc.with_rest({"LO": hprc.rest["LO"] + 1.0})
    assert _same(cache.samples(preset, moved, "LO"), channel_samples(preset, moved, "LO"))
    assert cache.computed == 7


def test_what_was_kept_of_a_recording_goes_with_it():
    preset = demo_preset()
    cache = SamplesCache()
    rec = hprc_recording().with_rest({})
    cache.samples(preset, rec, "LO")
    assert len(cache._kept) == 1
    del rec
    gc.collect()
    assert not cache._kept

