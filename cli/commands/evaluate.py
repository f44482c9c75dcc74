"""How well a preset predicts recordings it was not fitted on: per-channel RMSE and MAE (mm).

Each recording is compared with the model's trajectory plus that recording's own rest values
(the median over its rest segments), over its finite samples. Channels default to those both
the preset and the recording have. With ``--json`` prints one JSON object:
``{"recordings": [{"path": ..., "channels": {"LO": {"rmse_mm", "mae_mm", "n"}}}]}``.
"""

from __future__ import annotations

import argparse
import json
import sys

from core.errors import UserError
from core.params import CHANNELS

NAME = "evaluate"
HELP = "per-channel RMSE and MAE (mm) of a preset on recordings"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", required=True, metavar="PRESET", help="the preset (.json)")
    parser.add_argument("recordings", nargs="+", metavar="RECORDING", help="recording files")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help=f"channels to compare (known: {' '.join(CHANNELS)})")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")


def run(args: argparse.Namespace) -> int:
    from core.metrics import recording_errors
    from core.preset import Preset

    preset = Preset.load(args.preset)
    if args.channels:
        bad = [c for c in args.channels if c not in CHANNELS]
        if bad:
            raise UserError(f"unknown channel {bad[0]!r} (known: {', '.join(CHANNELS)})")
    from core.loaders import load_recording as load

    out = []
    notes: list[str] = []
    for path in args.recordings:
        rec = load(path, label_map=preset.label_map)
        if args.channels:
            chans = [c for c in args.channels if c in rec.channels]
            for c in args.channels:
                if c not in rec.channels:
                    notes.append(f"{path}: no {c} channel")
        else:
            in_preset = {c for chs in preset.phonemes.values() for c in chs}
            chans = [c for c in CHANNELS if c in rec.channels and c in in_preset]
        if not rec.phones:
            notes.append(f"{path}: no phone labels; the model stays at rest")
        labels = [s.label for s in rec.phones]
        missing = preset.missing(labels)
        if missing:
            notes.append(f"{path}: the preset has no entry or class for {', '.join(missing)} "
                         "(defaults used)")
        borrowed = preset.from_classes(labels)
        if borrowed:
            notes.append(f"{path}: values from classes: "
                         f"{'; '.join(r.describe() for r in borrowed)}")
        errs = recording_errors(preset, rec, chans)
        out.append({"path": str(path), "channels": {c: e.to_json() for c, e in errs.items()}})
    if args.json:
        print(json.dumps({"recordings": out}, allow_nan=False))
        return 0
    for n in notes:
        print(f"note: {n}", file=sys.stderr)
    w = max([len(r["path"]) for r in out] + [9])
    print(f"{'recording':<{w}}  ch      RMSE     MAE      n   (mm)")
    for r in out:
        for c, e in r["channels"].items():
            rm = "-" if e["rmse_mm"] is None else f"{e['rmse_mm']:.3f}"
            ma = "-" if e["mae_mm"] is None else f"{e['mae_mm']:.3f}"
            print(f"{r['path']:<{w}}  {c:<4}  {rm:>7}  {ma:>6}  {e['n']:>5}")
        if not r["channels"]:
            print(f"{r['path']:<{w}}  (no channel in common with the preset)")
    mae = [e["mae_mm"] for r in out for e in r["channels"].values() if e["mae_mm"] is not None]
    if mae:
        print(f"mean MAE over {len(mae)} channel(s): {sum(mae) / len(mae):.3f} mm")
    return 0
