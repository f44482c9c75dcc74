"""Every command that reads a file works under an address-space limit (``ulimit -v``, common
on shared lab servers), and a file too large to read is refused in one line.

Each command runs in a subprocess that limits its own address space to 4 GiB before it
imports anything (``resource.setrlimit(RLIMIT_AS)``): enough for the program and its
libraries, not for a buffer of the 4 GiB a recording may have, so a reader that asks for its
limit up front fails.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from core.files import MAX_RECORDING_BYTES
from tests.paths import DATA, DEMO_PRESET, EMU, HPRC, HPRC_SESSION, MOCHA, ROOT

resource = pytest.importorskip("resource")

LIMIT = 4 << 30
AG501 = DATA / "ag501" / "0021.pos"
MOCHA_LAB = MOCHA.with_suffix(".lab")


#: the child limits itself, then runs ``coartic`` (no preexec_fn: forking a process that
#: runs threads, as one that imported jax does, may deadlock)
BOOT = ("import resource, runpy, sys; "
        f"resource.setrlimit(resource.RLIMIT_AS, ({LIMIT}, {LIMIT})); "
        "sys.argv[0] = 'coartic'; runpy.run_module('cli.main', run_name='__main__')")


def coartic(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu"}
    return subprocess.run([sys.executable, "-c", BOOT, *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("args", [
    ("inspect", HPRC, MOCHA, EMU, AG501),
    ("synth", "--preset", DEMO_PRESET, "--labels", MOCHA_LAB, "--out", "{tmp}/s.csv"),
    ("evaluate", "--preset", DEMO_PRESET, HPRC, MOCHA),
    ("adapt", "--preset", DEMO_PRESET, MOCHA, "--out", "{tmp}/a.json"),
    ("export", HPRC_SESSION, "--out", "{tmp}/e.json"),
    ("fit", HPRC_SESSION, "--channels", "LO", "--max-iter", "2", "--starts", "1"),
], ids=lambda a: a[0])
def test_commands_read_their_files_under_an_address_space_limit(tmp_path, args):
    run = coartic(*(str(a).format(tmp=tmp_path) for a in args))
    assert run.returncode in (0, 1), run.stderr  # 1: a fit that failed is not a read
    assert "MemoryError" not in run.stderr and "too large" not in run.stderr, run.stderr
    assert "Traceback" not in run.stderr, run.stderr


@pytest.mark.parametrize("size, words", [
    (MAX_RECORDING_BYTES + 1, "too large"),  # over the limit: refused before reading
    (MAX_RECORDING_BYTES - (1 << 20), "do not fit in the memory"),  # under it, not in memory
], ids=["over-limit", "out-of-memory"])
def test_a_file_too_large_to_read_is_one_line(tmp_path, size, words):
    big = tmp_path / "big.lab"
    with open(big, "wb") as fh:  # sparse: no disk space is used
        fh.truncate(size)
    run = coartic("synth", "--preset", DEMO_PRESET, "--labels", big, "--out", tmp_path / "o.csv")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "big.lab" in lines[0], run.stderr
    assert not (tmp_path / "o.csv").exists()
