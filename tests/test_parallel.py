"""Independent tasks on Dask (:mod:`core.parallel`): a selection's folds and a corpus
``evaluate``'s recordings give the same figures on a 2-worker local cluster as in this
process, a worker that dies has its task run again, and the command line takes
``--workers`` / ``--scheduler``.

One cluster serves the whole module (its workers start once). The selection runs on a
SYNTHETIC corpus of six short utterances (lip opening only) with two candidates, so that the
workers' compiles stay short.
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import pytest

from bench.synthetic_corpus import CorpusSpec, make_corpus
from cli.commands.evaluate import compare, pooled
from core.loaders import load_recording
from core.options import RefineOptions
from core.parallel import InProcess, OnDask, mapper
from core.preset import Preset
from core.selection import GRID, select
from core.session import Session
from tests.paths import DEMO_PRESET, EMU, HPRC, MOCHA, ROOT

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    """A client of a local cluster of two worker processes (one thread each)."""
    with mapper(workers=2) as m:
        yield m


@pytest.fixture(scope="module")
def small_corpus(tmp_path_factory):
    seed = Preset.load(DEMO_PRESET)
    spec = CorpusSpec(n_utterances=6, channels=("LO",), words=(2, 3), seed=5)
    c = make_corpus(tmp_path_factory.mktemp("par") / "SYNTHETIC-corpus", seed, spec)
    recs = [(p.name, load_recording(p, label_map=seed.label_map)) for p in c.paths]
    return c, recs


def _selection(c, recs, m):
    options = replace(RefineOptions(channels=["LO"]), max_iter=8)
    return select(Session.new(c.seed.copy()), recs, [], options, grid=(GRID[0], GRID[3]),
                  mapper=m)


def test_the_selection_on_a_cluster_gives_the_same_figures(small_corpus, cluster):
    c, recs = small_corpus
    here = _selection(c, recs, InProcess())
    there = _selection(c, recs, cluster)
    assert isinstance(cluster, OnDask)
    assert here.selection["method"] == "cross-validation"
    for key in ("seed_cv_rmse_mm", "seed_fold_rmse_mm", "chosen", "expected_rmse_mm",
                "noise_mm"):
        assert there.selection[key] == here.selection[key], key
    for a, b in zip(here.selection["candidates"], there.selection["candidates"], strict=True):
        assert a["cv_rmse_mm"] == b["cv_rmse_mm"] and a["fold_rmse_mm"] == b["fold_rmse_mm"]
    assert there.proposal.to_json()["phonemes"] == here.proposal.to_json()["phonemes"]


def test_evaluate_on_a_cluster_gives_the_same_figures(cluster):
    preset = Preset.load(DEMO_PRESET)
    paths = [str(HPRC), str(MOCHA), str(EMU)]
    notes_here: list[str] = []
    notes_there: list[str] = []
    done: list[tuple[int, int]] = []
    here = compare(preset, paths, None, notes_here)
    there = compare(preset, paths, None, notes_there, None, cluster,
                    lambda n, t: done.append((n, t)))
    assert [r.path for r in there] == paths  # the recordings' order, whatever finished first
    assert notes_there == notes_here
    for a, b in zip(here, there, strict=True):
        assert a.samples.keys() == b.samples.keys() and a.samples
        for ch in a.samples:
            assert a.samples[ch].figures().to_json() == b.samples[ch].figures().to_json()
    assert ({c: e.to_json() for c, e in pooled(here).items()}
            == {c: e.to_json() for c, e in pooled(there).items()})
    assert done[-1] == (3, 3) and len(done) == 3


def _dies_once(marker: str, x: int) -> tuple[int, int]:
    """Kills its worker process the first time it runs on ``x == 2`` (a marker file says it
    did), then returns ``x * x`` and its process id."""
    path = Path(marker)
    if x == 2 and not path.exists():
        path.write_text("died")
        os._exit(1)
    return x * x, os.getpid()


def test_a_task_whose_worker_dies_is_run_again(cluster, tmp_path):
    from functools import partial

    marker = tmp_path / "died"
    out = cluster.map(partial(_dies_once, str(marker)), [1, 2, 3, 4])
    assert marker.exists()  # a worker did die on the way
    assert [v for v, _ in out] == [1, 4, 9, 16]


def test_a_task_that_raises_is_reported_after_its_retries(cluster):
    with pytest.raises(ZeroDivisionError):
        cluster.map(_inverse, [1, 0])


def _inverse(x: int) -> float:
    return 1 / x


def test_the_command_line_takes_a_scheduler_and_says_what_is_wrong(cluster, capsys,
                                                                   monkeypatch):
    from cli.main import main
    from core import parallel

    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", "1s")

    paths = [str(HPRC)]
    assert main(["evaluate", "--preset", str(DEMO_PRESET), *paths, "--json",
                 "--workers", "0"]) == 2
    assert "--workers must be at least 1" in capsys.readouterr().err
    assert main(["fit", str(ROOT / "sessions" / "hprc.json"), "--workers", "2"]) == 2
    assert "give --select too" in capsys.readouterr().err
    assert main(["evaluate", "--preset", str(DEMO_PRESET), *paths, "--json",
                 "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot start the work on the scheduler tcp://127.0.0.1:9" in err
    address = cluster.client.scheduler.address
    assert main(["evaluate", "--preset", str(DEMO_PRESET), *paths, "--json",
                 "--scheduler", address]) == 0
    there = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "--preset", str(DEMO_PRESET), *paths, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == there
