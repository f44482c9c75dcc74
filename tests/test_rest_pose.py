"""The talking-head formats hold the face at rest in a pause: a speaker profile's offset
and a fitted rest target are the level of the pauses, no movement of the face."""

from __future__ import annotations

import numpy as np
import pytest

from cli.main import main
from core import animation
from core.labels import REST
from core.preset import Preset
from tests.paths import DEMO_PRESET, MOCHA

#: 1 s pauses around a few phones of the demo's inventory
PHONES = "_:1000 b:80 a:120 m:90 u:150 _:1000"
FPS = 50


def _pause_frames(n: int) -> np.ndarray:
    """Frames deep in the two pauses (beyond 0.5 s from the speech), out of ``n``."""
    t = np.arange(n) / FPS
    speech = (1.0, 1.44)
    return (t < speech[0] - 0.5) | (t > speech[1] + 0.5)


def _synth(preset, out, fmt):
    assert main(["synth", "--preset", str(preset), "--phones", PHONES, "--format", fmt,
                 "--fps", str(FPS), "--out", str(out)]) == 0
    return out.read_text().splitlines()


@pytest.fixture(scope="module")
def adapted(tmp_path_factory):
    """The demo preset with the speaker profile `coartic adapt` fits on the MOCHA sentence."""
    out = tmp_path_factory.mktemp("adapt") / "adapted.json"
    assert main(["adapt", "--preset", str(DEMO_PRESET), str(MOCHA), "--out", str(out)]) == 0
    preset = Preset.load(out)
    assert max(abs(p.offset_mm) for p in preset.speaker.values()) > 0.3
    return out


def test_live_link_and_fap_are_neutral_in_a_pause_under_a_speaker_profile(tmp_path, adapted):
    rows = _synth(adapted, tmp_path / "a.csv", "livelink")[1:]
    weights = np.array([[float(v) for v in r.split(",")[2:]] for r in rows])
    pause = _pause_frames(len(rows))
    assert pause.sum() > 40 and np.all(weights[pause] == 0.0)
    assert weights[~pause].max() > 0.3  # the speech still moves the face
    fap = _synth(adapted, tmp_path / "a.fap", "fap")[1:]
    values = np.array([[int(v) for v in line.split()[1:]] for line in fap[1::2]])
    assert np.all(values[pause] == 0) and np.abs(values[~pause]).max() > 50
    # the trajectories CSV still carries the profile: its offset in a pause, as evaluate and
    # the drawing see it
    header = _synth(adapted, tmp_path / "t.csv", "csv")[0].split(",")
    csv = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    offset = Preset.load(adapted).speaker["LO"].offset_mm
    np.testing.assert_allclose(csv[pause, header.index("LO_mm")], offset, atol=5e-7)


def test_a_fitted_rest_target_is_the_neutral_face(demo_preset):
    preset = demo_preset.copy()
    for ch in ("LO", "LLO", "ULP"):
        preset.set(REST, ch, "T", -2.0 if ch == "LO" else 1.5)  # as a fit may leave it
    from core.recording import Segment

    phones = [Segment("sil", 0.0, 1.0), Segment("B", 1.0, 1.08), Segment("AA", 1.08, 1.2),
              Segment("sil", 1.2, 2.2)]
    anim = animation.animate(preset, phones, FPS)
    pause = (anim.times < 0.5) | (anim.times > 1.7)
    assert np.allclose(anim.channels["LO"][pause], -2.0, atol=1e-6)  # the model: unchanged
    w, _ = animation.arkit_weights(anim, animation.load_mapping("arkit"))
    assert np.abs(w[pause]).max() < 1e-6
    _, faps = animation.fap_values(anim, animation.load_mapping("fap"))
    assert np.all(faps[pause] == 0)
    # a target's weight is its distance from the rest target: B closes the lips fully
    b = np.argmin(np.abs(anim.times - 1.04))
    close = animation.ARKIT_SHAPES.index("MouthClose")
    assert w[b, close] > 0.5
