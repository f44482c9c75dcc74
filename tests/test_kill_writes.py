"""Writes killed with SIGKILL at random moments leave either the old file or the complete new
one: ``synth --out``, ``export --out``, session save (and so autosave, which is the same
writer) and ``fit --out``. A server process imports coartic once and forks a writer that
writes two alternating versions in a loop; the test kills it at a random moment and checks
the target."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from core.preset import Preset
from core.session import Session
from tests.paths import DATA, ROOT, SESSIONS

_SERVER = r'''
import os, sys
from pathlib import Path
from cli.main import main
from core.session import Session

kind, folder = sys.argv[1], Path(sys.argv[2])
target = folder / "target"
def synth(i):
    main(["synth", "--preset", str(folder / "preset.json"), "--labels", str(folder / "x.lab"),
          "--out", str(target), "--rate", "1000" if i % 2 else "500"])
def export(i):
    main(["export", str(folder / ("a.json" if i % 2 else "b.json")), "--out", str(target)])
sessions = [Session.load(folder / "a.json"), Session.load(folder / "b.json")]
def save(i):
    sessions[i % 2].save(target)
op = {"synth": synth, "export": export, "save": save}[kind]
devnull = os.open(os.devnull, os.O_WRONLY)
out = os.dup(1)
os.dup2(devnull, 1)
op(0)
os.rename(target, folder / "ref0")
op(1)
os.rename(target, folder / "ref1")
op(0)
os.write(out, b"ready\n")
for line in sys.stdin:
    pid = os.fork()
    if pid == 0:
        i = 1
        while True:
            op(i)
            i += 1
    os.write(out, f"{pid}\n".encode())
    os.waitpid(pid, 0)
    os.write(out, b"dead\n")
'''


def _prepare(folder: Path) -> None:
    (folder / "preset.json").write_bytes((SESSIONS / "demo_preset.json").read_bytes())
    (folder / "x.lab").write_bytes((DATA / "mocha" / "fsew0_001.lab").read_bytes())
    a = Session.load(SESSIONS / "hprc.json")
    a.save(folder / "a.json")
    b = Session.load(SESSIONS / "hprc.json")
    b.preset.set("B", "LO", "T", -3.25)
    b.history = []
    b.save(folder / "b.json")


def _same_version(kind: str, got: Path, refs: list[Path]) -> bool:
    data = got.read_bytes()
    if kind == "synth":
        return any(data == r.read_bytes() for r in refs)
    if kind == "export":
        phon = Preset.load(got).to_json()["phonemes"]
        return any(phon == Preset.load(r).to_json()["phonemes"] for r in refs)
    return any(json.loads(data) == json.loads(r.read_bytes()) for r in refs)


@pytest.mark.parametrize("kind, kills", [("synth", 12), ("export", 12), ("save", 20)])
def test_a_killed_write_leaves_the_old_or_the_new_file(tmp_path, kind, kills):
    _prepare(tmp_path)
    server = subprocess.Popen([sys.executable, "-c", _SERVER, kind, str(tmp_path)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, cwd=ROOT,
                              text=True, bufsize=1)
    try:
        assert server.stdout.readline().strip() == "ready"
        refs = [tmp_path / "ref0", tmp_path / "ref1"]
        rng = random.Random(f"{kind}-kills")
        for _ in range(kills):
            server.stdin.write("go\n")
            server.stdin.flush()
            pid = int(server.stdout.readline())
            time.sleep(rng.uniform(0.0, 0.12))
            os.kill(pid, signal.SIGKILL)
            assert server.stdout.readline().strip() == "dead"
            assert _same_version(kind, tmp_path / "target", refs)
    finally:
        server.kill()
        server.wait(10)


def test_a_killed_fit_out_leaves_the_old_or_the_new_session(tmp_path):
    _prepare(tmp_path)
    target = tmp_path / "fitted.json"
    old = (tmp_path / "a.json").read_bytes()
    target.write_bytes(old)
    code = ("import sys\nfrom cli.main import main\n"
            "while True:\n"
            f"    main(['fit', {str(tmp_path / 'a.json')!r}, '--backend', 'scipy', "
            f"'--max-iter', '1', '--out', {str(target)!r}])\n")
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        rng = random.Random("fit-kill")
        deadline = time.monotonic() + 30
        while target.read_bytes() == old and time.monotonic() < deadline:
            time.sleep(0.05)  # until the first fit wrote
        assert target.read_bytes() != old, "fit --out never wrote"
        time.sleep(rng.uniform(0.0, 1.5))
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    s = Session.load(target)  # complete: it parses and validates
    assert s.history and s.history[-1].accepted
