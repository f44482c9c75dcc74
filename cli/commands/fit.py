"""Refine a session's free parameters on its recordings (the guarded refinement, headless).

Seeded from the session's current values; prints per-channel RMSE and MAE (mm) before and
after for every recording, then the status, the parameters that ended on a bound or did not
move, and strong correlations. Nothing is written unless ``--out`` is given: asking for
``--out`` accepts the proposal, i.e. the written session's values are the proposal and its
history holds the seed and the proposal (accepted). ``--out`` may be the session itself.
Options not given come from the session's ``settings``. With ``--json`` prints one JSON
object: ``{"before": {"recordings": [...]}, "after": {"recordings": [...]}, "status": ...}``.
Exit status: 0 for a usable fit, 1 when the fit failed (nothing is written), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from core.errors import UserError
from core.params import CHANNELS

NAME = "fit"
HELP = "refine a session's free parameters on its recordings (headless)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("session", metavar="SESSION", help="the session file (.json)")
    parser.add_argument("--channels", nargs="+", metavar="CH",
                        help=f"channels to fit (default: the session's; known: "
                             f"{' '.join(CHANNELS)})")
    parser.add_argument("--out", metavar="SESSION",
                        help="accept the proposal and write the session here")
    parser.add_argument("--json", action="store_true", help="print one JSON object only")
    parser.add_argument("--backend", choices=("jaxopt", "scipy"), help="solver backend")
    parser.add_argument("--max-iter", type=int, metavar="N", help="iteration cap")
    parser.add_argument("--max-time", type=float, metavar="S", help="time cap in seconds")
    parser.add_argument("--lambda", dest="reg_lambda", type=float, metavar="L",
                        help="regularisation towards the seed (mm^2 per trust half-width^2)")
    parser.add_argument("--starts", type=int, metavar="N", help="number of starts (multi-start)")
    parser.add_argument("--seed", type=int, metavar="N", help="random seed of the multi-start")
    parser.add_argument("--accept-changed", action="store_true",
                        help="use recordings whose checksum differs from the session's")


def errors_json(recordings: list[Any], names: list[str], table: dict) -> dict[str, Any]:
    """``{"recordings": [{"path", "channels": {ch: {rmse_mm, mae_mm, n}}}]}``."""
    out = []
    for rec, nm in zip(recordings, names, strict=True):
        chs = table.get(nm, {})
        out.append({"path": str(rec.path), "channels": {c: e.to_json() for c, e in chs.items()}})
    return {"recordings": out}


def _fmt(v: float) -> str:
    return "      -" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:7.3f}"


def run(args: argparse.Namespace) -> int:
    from core.session import Session

    session = Session.load(args.session)
    recordings, problems = session.load_recordings(accept_changed=args.accept_changed)
    if not recordings:
        why = "; ".join(problems) if problems else "the session has no recordings"
        raise UserError(f"nothing to fit: {why}", args.session)
    channels = args.channels or session.fit_channels or ["LO"]
    bad = [c for c in channels if c not in CHANNELS]
    if bad:
        raise UserError(f"unknown channel {bad[0]!r} (known: {', '.join(CHANNELS)})")
    for name, v in (("--max-iter", args.max_iter), ("--starts", args.starts)):
        if v is not None and v < 1:
            raise UserError(f"{name} must be at least 1")
    if args.max_time is not None and not args.max_time > 0:
        raise UserError("--max-time must be positive")
    if args.reg_lambda is not None and not args.reg_lambda >= 0:
        raise UserError("--lambda must be >= 0")

    from core.refine import RefineOptions, refine

    try:
        options = RefineOptions.from_settings(
            session.settings, channels, backend=args.backend, max_iter=args.max_iter,
            max_time_s=args.max_time, reg_lambda=args.reg_lambda, n_starts=args.starts,
            random_seed=args.seed)
        options.check()
    except (TypeError, ValueError) as exc:
        raise UserError(f"bad refinement settings: {exc}", args.session) from None
    result = refine(recordings, session.preset, session, options)
    written = None
    entry_id = None
    if args.out and result.ok:
        entry = session.accept(result.history_entry())
        session.fit_channels = list(channels)
        written = session.save(args.out)
        entry_id = entry.id
    names = list(result.before)
    if args.json:
        rec_by_name = _by_name(recordings, names)
        print(json.dumps({
            "session": str(args.session),
            "before": errors_json(rec_by_name, names, result.before),
            "after": errors_json(rec_by_name, names, result.after),
            "status": result.status.value, "message": result.message,
            "n_free": len(result.free), "n_evals": result.n_evals,
            "elapsed_s": result.elapsed_s, "random_seed": result.random_seed,
            "at_bound": ["/".join(k) for k in result.at_bound],
            "unmoved": ["/".join(k) for k in result.unmoved],
            "out": None if written is None else str(written), "history_id": entry_id,
            "problems": problems,
        }, allow_nan=False))
    else:
        _print_text(args, result, problems, written, entry_id)
    return 0 if result.ok else 1


def _by_name(recordings: list[Any], names: list[str]) -> list[Any]:
    by = {Path(str(r.path)).name: r for r in recordings}
    out = []
    for nm in names:
        out.append(by.get(nm.split("#")[0], recordings[0]))
    return out


def _print_text(args, result, problems, written, entry_id) -> None:
    for p in problems:
        print(f"warning: {p}", file=sys.stderr)
    print(f"fit {args.session}: {len(result.free)} free parameters, channels "
          f"{' '.join(result.options.channels)}, backend {result.backend}")
    w = max([len(n) for n in result.before] + [9])
    print(f"{'recording':<{w}}  ch    RMSE before  MAE before  RMSE after  MAE after   (mm)")
    for nm, chs in result.before.items():
        for ch, b in chs.items():
            a = result.after.get(nm, {}).get(ch)
            print(f"{nm:<{w}}  {ch:<4}  {_fmt(b.rmse_mm):>11}  {_fmt(b.mae_mm):>10}  "
                  f"{_fmt(a.rmse_mm if a else None):>10}  {_fmt(a.mae_mm if a else None):>9}")
    print(f"status: {result.status.value}: {result.message}")
    print(f"{result.n_evals} residual and {result.n_jac} Jacobian evaluations in "
          f"{result.elapsed_s:.2f} s")
    if result.at_bound:
        items = [f"{'/'.join(k)} ({result.bound_side.get(k, '')})" for k in result.at_bound]
        print(f"at a bound ({len(items)}): " + ", ".join(items[:20])
              + (" ..." if len(items) > 20 else ""))
    if result.unmoved:
        print(f"did not move ({len(result.unmoved)}): "
              + ", ".join("/".join(k) for k in result.unmoved[:20])
              + (" ..." if len(result.unmoved) > 20 else ""))
    if result.correlations:
        top = result.correlations[:5]
        print("strong correlations: " + ", ".join(
            f"{'/'.join(a)} ~ {'/'.join(b)} ({r:+.3f})" for a, b, r in top)
            + (f" (+{len(result.correlations) - 5} more)" if len(result.correlations) > 5
               else ""))
    if written is not None:
        print(f"accepted: wrote {written} (history entry {entry_id})")
    elif args.out:
        print("not written: the fit did not produce a usable proposal")
    else:
        print("not written: pass --out SESSION to accept the proposal")
