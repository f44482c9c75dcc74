"""Progress on the terminal: ``coartic fit`` and ``evaluate`` show a tqdm bar (done of all,
rate, ETA) on stderr with ``--progress`` (or when stderr is a terminal), and stdout, the
JSON, is the same with it as without."""

from __future__ import annotations

import json

from cli.main import main
from tests.paths import DEMO_PRESET, EMU, HPRC, MOCHA, SESSIONS


def _run(capsys, argv):
    assert main([str(a) for a in argv]) == 0
    return capsys.readouterr()


def test_fit_shows_its_iterations_on_stderr_and_leaves_stdout_alone(capsys):
    argv = ["fit", SESSIONS / "hprc.json", "--channels", "LO", "--max-iter", "3", "--json"]
    quiet = _run(capsys, argv)
    shown = _run(capsys, [*argv, "--progress"])
    assert quiet.err == ""  # not a terminal, not asked
    a, b = json.loads(quiet.out), json.loads(shown.out)
    a.pop("elapsed_s"), b.pop("elapsed_s")
    assert a == b
    last = shown.err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("fit: 100%") and "3/3 [" in last and ("it/s" in last or "s/it" in last)
    assert "cost " in last


def test_evaluate_counts_its_recordings_on_stderr(capsys):
    argv = ["evaluate", "--preset", DEMO_PRESET, HPRC, MOCHA, EMU, "--json"]
    quiet = _run(capsys, argv)
    shown = _run(capsys, [*argv, "--progress"])
    assert quiet.err == "" and shown.out == quiet.out
    last = shown.err.replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith("evaluate: 100%") and "3/3 [" in last and "rec/s" in last
