"""Refine a session's free parameters on its recordings (the guarded refinement, headless).

Seeded from the session's current values. Recordings with role ``fit`` are fitted (with a
``fit_span``, only that part; the rest of the recording validates), recordings with role
``validate`` only judge the fit. Prints first, per channel, what the refinement decided in
words (the proposal kept, and what the validation frames found; or the seed kept, and why);
then per channel, for every recording and pooled, the RMSE before and after on the fitted and
on the validation frames, with the proposal's MAE, Pearson r, the rest baseline (the
do-nothing model) and the speaker-adapted RMSE; says in words when a channel overfits (fit
error down, validation error up); then the status and the parameters worth a look (at a
bound, strongly correlated, unmoved).

``--select`` runs the model selection (:mod:`core.selection`): the refinement under several
settings (the prior's strength, which parameters move), cross-validated over the fit
recordings (folds of utterances), keeping per channel the setting with the lowest
cross-validated error (or the seed where none beats it), refitted on all fit recordings.
Validation recordings and held-out spans take no part in it: they judge the final preset.

Nothing is written unless ``--out`` is given: asking for ``--out`` accepts the proposal, i.e.
the written session's values are the proposal and its history holds the seed and the
proposal (accepted). ``--out`` may be the session itself. Options not given come from the
session's ``settings``. With ``--json`` prints one JSON object: ``{"before": {"recordings":
[...]}, "after": {...}, "validation": {"before": {...}, "after": {...}}, "status": ...}``.
The data are those of the session, through its low-pass filter if it sets one (``lowpass``,
docs/formats.md); the report's first line and the JSON's ``"data"`` say which: ``"raw"`` or
``"filtered 12 Hz, order 4"``.
``--workers N`` runs ``--select``'s folds on a local Dask cluster of N processes,
``--scheduler ADDRESS`` on an existing one (the figures are the same as in this process).
Progress (a bar on stderr: fits or iterations done, rate, ETA) shows when stderr is a
terminal, or always with ``--progress``; never on stdout.
Exit status: 0 for a usable fit, 1 when the fit failed (nothing is written), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from cli import running
from cli.commands.evaluate import check_channels
from core.errors import UserError
from core.metrics import ErrorStats
from core.options import TIES
from core.params import CHANNELS
from core.phonemes import LEVELS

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
    parser.add_argument("--folds", choices=("utterance", "speaker"), default="utterance",
                        help="what --select's cross-validation holds out together: an "
                             "utterance (new speech of the speakers fitted; the default) or "
                             "a speaker (a new speaker)")
    parser.add_argument("--select", action="store_true",
                        help="model selection: the prior's strength and what moves chosen by "
                             "cross-validation over the fit recordings, then a refit on all")
    parser.add_argument("--backend", choices=("jaxopt", "scipy"), help="solver backend")
    parser.add_argument("--max-iter", type=int, metavar="N", help="iteration cap")
    parser.add_argument("--max-time", type=float, metavar="S", help="time cap in seconds")
    parser.add_argument("--lambda", dest="reg_lambda", type=float, metavar="L",
                        help="regularisation towards the seed (mm^2 per trust half-width^2)")
    parser.add_argument("--tie", choices=TIES,
                        help="phonemes of a class share their values (class), move together "
                             "by one shift (shift), or not (phoneme)")
    parser.add_argument("--tie-level", choices=LEVELS[1:],
                        help="the classes --tie class / shift use (core/phonemes.py; "
                             "default: the session's, narrow)")
    parser.add_argument("--offsets", choices=("on", "off"),
                        help="fit an offset per recording and channel (default: on with "
                             "several recordings)")
    parser.add_argument("--starts", type=int, metavar="N", help="number of starts (multi-start)")
    parser.add_argument("--seed", type=int, metavar="N", help="random seed of the multi-start")
    parser.add_argument("--accept-changed", action="store_true",
                        help="use recordings whose checksum differs from the session's")
    running.add_arguments(parser, "--select's folds")


def errors_json(table: dict[str, dict[str, ErrorStats]], paths: dict[str, str]
                ) -> dict[str, Any]:
    """``{"recordings": [{"id", "path", "channels": {ch: {rmse_mm, mae_mm, n, ...}}}]}``."""
    return {"recordings": [
        {"id": name, "path": paths.get(name, name),
         "channels": {c: e.to_json() for c, e in chs.items()}}
        for name, chs in table.items()]}


def run(args: argparse.Namespace) -> int:
    from core import report
    from core.conditioning import data_text
    from core.options import RefineOptions
    from core.recording import rate_text
    from core.session import HELD_OUT, Session, fit_and_validation
    from core.speakers import part_speakers

    session = Session.load(args.session)
    pairs, problems = session.load_all(accept_changed=args.accept_changed)
    if not pairs:
        why = "; ".join(problems) if problems else "the session has no recordings"
        raise UserError(f"nothing to fit: {why}", args.session)
    unfiltered = [ref.id for ref, rec in pairs if rec.lowpass != session.lowpass]
    if unfiltered:
        raise UserError(f"the session's low-pass filter ({data_text(session.lowpass)}) cannot "
                        f"be applied to {', '.join(unfiltered)}: "
                        + "; ".join(problems), args.session)
    data = data_text(session.lowpass)
    channels = args.channels or session.fit_channels or ["LO"]
    check_channels(channels)
    for flag, v in (("--max-iter", args.max_iter), ("--starts", args.starts)):
        if v is not None and v < 1:
            raise UserError(f"{flag} must be at least 1")
    if args.max_time is not None and not args.max_time > 0:
        raise UserError("--max-time must be positive")
    if args.reg_lambda is not None and not args.reg_lambda >= 0:
        raise UserError("--lambda must be >= 0")
    if (args.workers is not None or args.scheduler) and not args.select:
        raise UserError("--workers and --scheduler run --select's folds: give --select too")
    try:
        options = RefineOptions.from_settings(
            session.settings, channels, backend=args.backend, max_iter=args.max_iter,
            max_time_s=args.max_time, reg_lambda=args.reg_lambda, n_starts=args.starts,
            random_seed=args.seed, tie=args.tie, tie_level=args.tie_level,
            adapt_offset=None if args.offsets is None else args.offsets == "on")
        options.check()
    except (TypeError, ValueError) as exc:
        raise UserError(f"bad refinement settings: {exc}", args.session) from None
    fit, validation = fit_and_validation(pairs)
    speakers = part_speakers(pairs)
    if not any(rec.phones for _, rec in fit):
        raise UserError("nothing to fit: no fit recording has phone labels", args.session)
    with running.engine(args) as mapper, \
            running.fit_progress(args, args.select, options.max_iter) as progress:
        if args.select:
            from core.selection import select

            result = select(session, fit, validation, options, speakers=speakers,
                            by_speaker=args.folds == "speaker", progress=progress,
                            mapper=mapper)
        else:
            from core.refine import refine

            result = refine([r for _, r in fit], session.preset, session, options,
                            names=[n for n, _ in fit], validation=validation,
                            speakers=speakers, progress=progress)
    written = entry_id = None
    if args.out and result.ok:
        entry = session.accept(result.history_entry())
        session.fit_channels = list(channels)
        written = session.save(args.out)
        entry_id = entry.id
    paths = {ref.id: ref.path for ref, _ in pairs}
    paths.update({HELD_OUT.format(ref.id): ref.path for ref, _ in pairs})
    if args.json:
        print(json.dumps({
            "session": str(args.session), "data": data,
            "before": errors_json(result.before, paths),
            "after": errors_json(result.after, paths),
            "validation": {"before": errors_json(result.validation_before, paths),
                           "after": errors_json(result.validation_after, paths)},
            "overfits": report.overfit_verdicts(result),
            "status": result.status.value, "message": result.message,
            "n_free": len(result.free), "n_evals": result.n_evals,
            "elapsed_s": result.elapsed_s, "random_seed": result.random_seed,
            "at_bound": ["/".join(k) for k in result.at_bound],
            "unmoved": ["/".join(k) for k in result.unmoved],
            "offsets_mm": result.offsets, "selection": result.selection or None,
            "statistics": result.statistics,
            "out": None if written is None else str(written), "history_id": entry_id,
            "problems": problems,
        }, allow_nan=False))
    else:
        for p in problems:
            print(f"warning: {p}", file=sys.stderr)
        for ref, rec in pairs:
            if ref.rate_override is not None:
                print(f"note: {ref.id}: speech rate {rate_text(rec)}", file=sys.stderr)
        print(report.fit_report(result, f"fit {args.session} (data {data})"))
        if written is not None:
            print(f"accepted: wrote {written} (history entry {entry_id})")
        elif args.out:
            print("not written: the fit did not produce a usable proposal")
        else:
            print("not written: pass --out SESSION to accept the proposal")
    return 0 if result.ok else 1
