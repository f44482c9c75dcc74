"""Fitting that learns from data, on a SYNTHETIC corpus (a known truth is what only synthetic
data can give): the data weighed as a sum over frames under a noise sd, a prior of fixed
strength, settings chosen by cross-validation over utterances, a refit on everything; and
what the product reports of it (``coartic fit --select --json``, the statistics).

The corpus is small (nine fitted utterances of three to five words, lip opening only) so
that the suite stays quick; bench/learning_curve.py runs the real thing, up to a hundred
utterances on three channels.
"""

from __future__ import annotations

import contextlib
import io
import json
from dataclasses import replace

import numpy as np
import pytest

from bench.synthetic_corpus import CorpusSpec, make_corpus
from cli.main import main as coartic
from core import metrics
from core.loaders import load_recording
from core.options import RefineOptions
from core.preset import Preset
from core.refine import errors_on, prepare_problem, refine
from core.selection import GRID, folds, select
from core.session import VALIDATE, Session
from tests.paths import DEMO_PRESET

N_FIT, N_TEST = 9, 6
LO = ["LO"]


def _run(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = coartic([str(a) for a in argv])
    return code, out.getvalue()


def _rmse(preset, parts):
    table = errors_on(preset, parts, LO)
    return metrics.pooled_errors(per["LO"] for per in table.values()).rmse_mm


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    seed = Preset.load(DEMO_PRESET)
    spec = CorpusSpec(n_utterances=N_FIT + N_TEST, channels=("LO",), words=(3, 5), seed=3)
    c = make_corpus(tmp_path_factory.mktemp("corpus") / "SYNTHETIC-corpus", seed, spec)
    recs = [(p.name, load_recording(p, label_map=seed.label_map)) for p in c.paths]
    return c, recs[:N_FIT], recs[N_FIT:]


@pytest.fixture(scope="module")
def cli_fit(corpus):
    """``coartic fit SESSION --select --out FITTED --json`` on the nine fit utterances and a
    validate recording: a test utterance whose lip movements are three times as large as
    they were (it must take no part in the choice)."""
    c, _, test = corpus
    folder = c.folder
    bad = folder / "SYNTHETIC-shifted.csv"
    lines = c.paths[N_FIT].read_text().splitlines()
    first = float(lines[1].split(",")[1])
    bad.write_text("\n".join([lines[0]] + [
        ",".join([t, f"{first + 3 * (float(v) - first):.4f}"])
        for t, v in (ln.split(",") for ln in lines[1:])]))
    bad.with_suffix(".lab").write_text(c.paths[N_FIT].with_suffix(".lab").read_text())
    s = Session.new(c.seed.copy())
    s.path = folder / "SYNTHETIC-session.json"
    for p in c.paths[:N_FIT]:
        s.add_recording(p)
    s.add_recording(bad)
    s.recordings[-1].role = VALIDATE
    s.fit_channels = LO
    s.save(s.path)
    fitted = folder / "SYNTHETIC-fitted.json"
    code, text = _run(["fit", s.path, "--select", "--out", fitted, "--json"])
    assert code == 0, text
    preset = folder / "SYNTHETIC-preset.json"
    assert _run(["export", fitted, "--out", preset])[0] == 0
    return json.loads(text), Preset.load(preset), s


def test_folds_keep_every_group_whole_and_are_balanced():
    groups = ["a", "a", "b", "c", "c", "c", "d", "e", "f"]
    parts = folds(groups, 3)
    assert len(parts) == 3 and sorted(i for p in parts for i in p) == list(range(9))
    for p in parts:  # a group never spans two folds
        assert all(groups[i] not in {groups[j] for q in parts if q is not p for j in q}
                   for i in p)
    assert max(map(len, parts)) - min(map(len, parts)) <= 1
    assert folds(groups, 3) == parts  # deterministic
    assert len(folds(["x", "y"], 5)) == 2 and len(folds(["x", "x"], 5)) == 1


def test_the_data_weigh_as_a_sum_and_the_prior_does_not_grow_with_them(corpus):
    """The data rows are residuals over the noise sd, the prior's rows sqrt(lambda) over the
    trust half-width: with four times the utterances the data weigh four times as much
    against the same prior, so a fit from them moves further from the seed, towards the
    truth."""
    c, fit, _ = corpus
    opts = RefineOptions(channels=LO, reg_lambda=1e4, noise_mm=0.7, min_tokens=1)
    few = prepare_problem([r for _, r in fit[:2]], c.seed, None, opts)
    many = prepare_problem([r for _, r in fit], c.seed, None, opts)
    for p in (few, many):
        np.testing.assert_allclose(p.batched.wdata, [1 / 0.7])
        n = len(p.params[0])
        np.testing.assert_allclose(p.batched.regw[0, :n], np.sqrt(1e4) / p.half[0, :n])
    assert many.n_data[0] > 3 * few.n_data[0]

    def error(preset):
        keys = [(ph, "LO", "T") for ph in c.truth.phonemes if ph != "#"]
        return np.sqrt(np.mean([(preset.get(*k) - c.truth.get(*k)) ** 2 for k in keys]))

    a = refine([r for _, r in fit[:2]], c.seed, None, opts)
    b = refine([r for _, r in fit], c.seed, None, opts)
    assert error(b.proposal) < error(a.proposal) < error(c.seed)


def test_fit_select_cross_validates_and_refits_on_everything(corpus, cli_fit):
    c, fit, test = corpus
    out, preset, _ = cli_fit
    sel = out["selection"]
    assert sel["method"] == "cross-validation" and sel["groups"] == "utterance"
    assert sel["n_groups"] == N_FIT and sel["folds"] == 5  # the validate recording: no group
    assert [x["label"] for x in sel["candidates"]] == [g.label for g in GRID]
    for row in sel["candidates"]:
        assert len(row["fold_rmse_mm"]["LO"]) == 5
    chosen = sel["chosen"]["LO"]
    assert chosen != "seed"
    # the refit is on every fit utterance, and what it kept is the lowest cross-validated RMSE
    assert {r["id"] for r in out["after"]["recordings"]} == {n for n, _ in fit}
    cv = {x["label"]: x["cv_rmse_mm"]["LO"] for x in sel["candidates"]}
    assert cv[chosen] == min(cv.values()) < sel["seed_cv_rmse_mm"]["LO"]
    # freeing k_R too goes on from the dominance's fit under the same prior: the seed's
    # blocking phonemes (k_R = 1) keep blocking, so it cannot do much worse than its start
    assert cv["T+q+c+k_R, λ=100"] <= 1.05 * cv["T+q+c, λ=100"]
    # it learnt: on utterances nobody fitted, near the truth and far below the seed
    seed_err, truth_err, fit_err = (_rmse(p, test) for p in (c.seed, c.truth, preset))
    assert fit_err < 0.6 * seed_err and fit_err < 1.8 * truth_err
    # and the cross-validated figure foresaw that error on new speech (from fits on four
    # fifths of the utterances: a little above what the refit on all of them does)
    st = out["statistics"]["LO"]
    assert st["cv_rmse_mm"] == pytest.approx(cv[chosen])
    assert fit_err < st["cv_rmse_mm"] < 1.6 * fit_err
    assert st["cv_sd_mm"] > 0 and st["folds"] == 5


def test_the_report_gives_noise_prior_and_tokens(corpus, cli_fit):
    c, fit, _ = corpus
    out, preset, _ = cli_fit
    st = out["statistics"]["LO"]
    # the noise assumed: what a targets-only fit leaves (estimated, not set); the residual sd
    # of the final fit comes near what the truth itself leaves (token jitter and noise)
    truth = _rmse(c.truth, fit)
    assert st["noise"] == "estimated" and st["noise_mm"] > st["residual_sd_mm"]
    assert st["residual_sd_mm"] == pytest.approx(truth, rel=0.35)
    assert st["reduced_chi2"] == pytest.approx((st["residual_sd_mm"] / st["noise_mm"]) ** 2,
                                               rel=1e-4)
    assert st["prior_frames"] == out["selection"]["chosen_candidate"]["LO"]["reg_lambda"]
    # the tokens: every labelled segment with data, counted per phoneme
    counts: dict[str, int] = {}
    for _, rec in fit:
        for s in rec.phones:
            ph = c.seed.label_map(s.label)
            counts[ph] = counts.get(ph, 0) + 1
    assert st["tokens"] == counts and st["frames"] > 0
    assert set(st["sparse"]) == {ph for ph, n in counts.items() if n < st["min_tokens"]}
    assert all(v == "seed" or v.startswith("with the ") for v in st["sparse"].values())
    # a sparse phoneme kept at the seed has the seed's values in the exported preset
    for ph, where in st["sparse"].items():
        if where == "seed":
            assert preset.params(ph, "LO") == c.seed.params(ph, "LO")


def test_validate_recordings_take_no_part_in_the_choice(corpus, cli_fit):
    """The same selection without the (15 mm off) validate recording: the same
    cross-validated table and the same choice. The validate recording judges the result."""
    c, fit, _ = corpus
    out, _, s = cli_fit
    alone = select(s, fit, [], RefineOptions(channels=LO))
    sel = out["selection"]
    assert alone.selection["chosen"] == sel["chosen"]
    for a, b in zip(alone.selection["candidates"], sel["candidates"], strict=True):
        assert a["cv_rmse_mm"]["LO"] == pytest.approx(b["cv_rmse_mm"]["LO"], rel=1e-9)
    val = out["validation"]["after"]["recordings"]
    assert [r["id"] for r in val] == ["SYNTHETIC-shifted.csv"]
    assert val[0]["channels"]["LO"]["rmse_mm"] > 3  # far off: the fit did not learn from it


def test_one_speaker_named_shares_one_rest_one_offset_and_one_profile(corpus, tmp_path):
    """Two readings by one speaker whose pauses sit differently (+2 mm on one): named as
    one speaker, they share the speaker's rest and offset, and the preset carries that
    speaker's profile, which evaluate and synth --speaker apply."""
    c, fit, _ = corpus
    s = Session.new(c.seed.copy())
    s.path = c.folder / "SYNTHETIC-speaker.json"
    for p in c.paths[:3]:
        s.add_recording(p)
    for ref in s.recordings:
        ref.speaker = "SYNTHETIC-speaker"
    s.fit_channels = LO
    s.save(s.path)
    pairs, problems = Session.load(s.path).load_all()
    assert not problems
    rests = {rec.rest["LO"] for _, rec in pairs}
    assert len(rests) == 1  # the speaker's, pooled over all their pauses
    own = [load_recording(p, label_map=c.seed.label_map).rest["LO"] for p in c.paths[:3]]
    assert min(own) <= rests.pop() <= max(own)
    fitted = c.folder / "SYNTHETIC-speaker-fitted.json"
    code, text = _run(["fit", s.path, "--out", fitted, "--json"])
    assert code == 0, text
    # one speaker: no offset to fit (it would trade off against every target); each
    # recording is judged against the speaker's rest
    assert json.loads(text)["offsets_mm"] == {}
    preset_path = tmp_path / "preset.json"
    assert _run(["export", fitted, "--out", preset_path])[0] == 0
    preset = Preset.load(preset_path)
    assert list(preset.speakers) == ["SYNTHETIC-speaker"]
    prof = preset.speakers["SYNTHETIC-speaker"]["LO"]
    assert prof.rest_mm == pytest.approx(pairs[0][1].rest["LO"])
    # evaluate --speaker: that rest and profile; an unknown speaker is refused by name
    code, text = _run(["evaluate", "--preset", preset_path, c.paths[0], "--speaker",
                       "SYNTHETIC-speaker", "--json"])
    assert code == 0
    assert json.loads(text)["speaker"]["LO"]["rest_mm"] == pytest.approx(prof.rest_mm)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert _run(["evaluate", "--preset", preset_path, c.paths[0], "--speaker", "nobody"])[
            0] == 2
    assert "no profile of speaker 'nobody'" in err.getvalue()
    # synth --speaker: positions from the speaker's rest
    out_csv = tmp_path / "out.csv"
    assert _run(["synth", "--preset", preset_path, "--phones", "_:200 AA:150 _:200",
                 "--out", out_csv, "--speaker", "SYNTHETIC-speaker"])[0] == 0
    plain_csv = tmp_path / "plain.csv"
    assert _run(["synth", "--preset", preset_path, "--phones", "_:200 AA:150 _:200",
                 "--out", plain_csv])[0] == 0
    a = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    b = np.loadtxt(plain_csv, delimiter=",", skiprows=1)
    lo = 1 + list(preset.channel_names()).index("LO")
    np.testing.assert_allclose(a[:, lo], prof.rest_mm + prof.offset_mm + prof.gain * b[:, lo],
                               atol=2e-3)


def test_an_older_sessions_prior_keeps_its_pull(tmp_path):
    """Schema 2 priced the prior against the mean squared error; schema 3 in frames' worth:
    a v2 lambda of 10 opens as 10 x 1000 frames."""
    from core.schema import V2_LAMBDA_FRAMES
    from tests.paths import HPRC_SESSION

    data = json.loads(HPRC_SESSION.read_text())
    data["schema_version"] = 2
    data["settings"] = replace(RefineOptions(), channels=["LO"]).to_json()
    del data["settings"]["channels"]
    for k in ("noise_mm", "min_tokens"):
        del data["settings"][k]
    data["settings"]["reg_lambda"] = 10.0
    old = tmp_path / "sessions" / "old.json"
    old.parent.mkdir()
    old.write_text(json.dumps(data).replace('"../data/', '"../../data/'))
    s = Session.load(old)
    assert s.settings.reg_lambda == 10.0 * V2_LAMBDA_FRAMES


def test_cancel_stops_the_selection_and_keeps_the_seed(corpus):
    """Cancel (the window's button) from another thread while the folds run: the selection
    stops at the next iteration and keeps the seed, saying so."""
    import threading

    from core.solvers import Status

    c, fit, _ = corpus
    cancel = threading.Event()
    seen = []

    def progress(info):
        seen.append(info)
        if info.get("stage") == "fold 2 of 5":
            cancel.set()

    res = select(Session.new(c.seed.copy()), fit, [], RefineOptions(channels=LO),
                 grid=GRID[:2], progress=progress, cancel=cancel)
    assert res.status is Status.CANCELLED and res.ok
    assert res.proposal.phonemes == c.seed.phonemes
    assert "cancelled" in res.message and res.selection["method"] == "none"
    assert not any(i.get("stage") == "fold 3 of 5" for i in seen)


def test_folds_by_speaker_hold_each_speaker_out_whole(corpus):
    """``--folds speaker``: the question is a new speaker, so each speaker's utterances stay
    in one fold; two speakers are too few to choose from, and the command says so."""
    c, _, _ = corpus
    s = Session.new(c.seed.copy())
    s.path = c.folder / "SYNTHETIC-two-speakers.json"
    for i, p in enumerate(c.paths[:6]):
        s.add_recording(p)
        s.recordings[-1].speaker = f"SYNTHETIC-S{i % 2 + 1}"
    s.fit_channels = LO
    s.save(s.path)
    code, text = _run(["fit", s.path, "--select", "--folds", "speaker", "--json"])
    assert code == 0, text
    sel = json.loads(text)["selection"]
    assert sel["groups"] == "speaker" and sel["n_groups"] == 2
    assert sel["why"].startswith("2 fit speakers: too few")
    # by utterance, the same six are enough
    code, text = _run(["fit", s.path, "--select", "--json"])
    sel = json.loads(text)["selection"]
    assert code == 0 and sel["method"] == "cross-validation" and sel["n_groups"] == 6
