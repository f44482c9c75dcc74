"""The structure users and other programs rely on: core without Qt, one command line."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import core
from tests.paths import ROOT


def test_importing_all_of_core_loads_no_qt():
    mods = [m.name for m in pkgutil.walk_packages(core.__path__, "core.")]
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}: importlib.import_module(m)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in "
        "('PySide6', 'pyqtgraph', 'shiboken6', 'gui', 'PyQt5', 'PyQt6')]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, check=True)
    assert out.stdout.strip() == "", f"core imports Qt or the GUI: {out.stdout}"
    assert len(mods) > 8


def test_every_subcommand_has_help():
    from cli.main import COMMANDS, build_parser

    parser = build_parser()
    for name in COMMANDS:
        sub = parser._subparsers._group_actions[0].choices[name]
        text = sub.format_help()
        assert name in text and len(text) > 80


def test_figures_command_writes_the_four_pngs(tmp_path):
    from cli.main import main

    assert main(["figures", "--out", str(tmp_path)]) == 0
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) == 4
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000
