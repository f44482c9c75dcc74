"""The one place where the GUI meets core's sessions, recordings, metrics and refinement.

Everything else in :mod:`gui` calls these functions, so an API change in core is absorbed
here. No model or fitting logic: each function forwards to core.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import UserError
from core.status import Status


def _module(*names: str) -> Any:
    for name in names:
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name not in {name, *name.split(".")[:1]} and not name.startswith(exc.name):
                raise
    return None


def session_module() -> Any:
    mod = _module("core.session")
    if mod is None:
        raise UserError("sessions are not available in this build (core.session is missing)")
    return mod


def load_session(path: str | Path) -> Any:
    return session_module().Session.load(path)


def new_session() -> Any:
    return session_module().Session.new()


def load_session_recordings(session: Any) -> tuple[list[Any], list[str]]:
    recs, problems = session.load_recordings()
    return list(recs), [str(p) for p in problems]


def add_recording(session: Any, path: str | Path) -> Any:
    """Load a recording file and add it to the session; returns the Recording."""
    return session.add_recording(path)


def detach_recording(session: Any, path: str | Path) -> tuple[Any, Any]:
    """Load a recording as the session would add it, without adding it: (recording, ref).

    The undo command then inserts both, and takes both out again on undo."""
    rec = session.add_recording(path)
    ref = session.recordings.pop()
    return rec, ref


def recording_refs(session: Any) -> list[Any]:
    return session.recordings


def insert_recording_ref(session: Any, index: int, recording: Any, ref: Any | None) -> None:
    if ref is not None:
        session.recordings.insert(index, ref)


def remove_recording_ref(session: Any, index: int) -> Any:
    refs = recording_refs(session)
    return refs.pop(index) if 0 <= index < len(refs) else None


def get_bound(session: Any, phoneme: str, channel: str, name: str) -> Any:
    return session.bound(phoneme, channel, name)


def set_bound(session: Any, phoneme: str, channel: str, name: str, bound: Any) -> None:
    session.set_bound(phoneme, channel, name, bound)


def make_bound(template: Any, **changes: Any) -> Any:
    """A copy of a ParamBound with some fields changed."""
    import dataclasses

    if dataclasses.is_dataclass(template):
        return dataclasses.replace(template, **changes)
    return template._replace(**changes)


def set_history(session: Any, entries: list[Any]) -> None:
    session.history[:] = entries


def save_session(session: Any, path: str | Path | None = None) -> None:
    session.save(path)


def session_json(session: Any) -> Any:
    """The session as JSON data (recording paths as stored: relative to the session's folder,
    absolute for a session never saved), for an autosave beside the session."""
    return session.to_json()


def history_entry(session: Any, result: Any, accepted: bool) -> Any:
    """The result as a history entry with a fresh id (not yet added to the session)."""
    entry = result.history_entry(accepted=accepted)
    session.record(entry)
    session.history.pop()
    return entry


# -- metrics -------------------------------------------------------------------------
def channel_errors(observed: np.ndarray, predicted: np.ndarray) -> tuple[float, float, int]:
    """(rmse_mm, mae_mm, n) over the frames where both are finite (core.metrics)."""
    from core import metrics

    e = metrics.channel_errors(observed, predicted)
    return float(e.rmse_mm), float(e.mae_mm), int(e.n)


# -- refinement ----------------------------------------------------------------------
def refine_module() -> Any:
    mod = _module("core.refine")
    if mod is None:
        raise UserError("refinement is not available in this build (core.refine is missing)")
    return mod


def refine_options(session: Any, **overrides: Any) -> Any:
    """The session's refinement options (its settings and fit channels), with ``overrides``."""
    mod = refine_module()
    return mod.RefineOptions.from_settings(session.settings, channels=session.fit_channels,
                                           **overrides)


def progress_text(info: Any) -> str:
    """One line for a progress report (whatever shape core sends)."""
    if info is None:
        return ""
    if isinstance(info, str):
        return info
    parts = []
    for name, fmt in (("iteration", "iteration {}"), ("n_evals", "{} evaluations"),
                      ("best_cost", "cost {:.4g} mm\u00b2"), ("message", "{}")):
        v = info.get(name) if isinstance(info, dict) else getattr(info, name, None)
        if v is not None:
            try:
                parts.append(fmt.format(v))
            except (ValueError, TypeError):
                parts.append(f"{name} {v}")
    return ", ".join(parts) if parts else str(info)


def _rmse(x: Any) -> float:
    v = getattr(x, "rmse_mm", None)
    if v is None and isinstance(x, dict):
        v = x.get("rmse_mm")
    return float("nan") if v is None else float(v)


def _mae(x: Any) -> float:
    v = getattr(x, "mae_mm", None)
    if v is None and isinstance(x, dict):
        v = x.get("mae_mm")
    return float("nan") if v is None else float(v)


def _by_channel(errors: Any) -> dict[str, list[Any]]:
    """Per-channel error stats from a result's ``before``/``after`` (per recording or not)."""
    out: dict[str, list[Any]] = {}
    if errors is None:
        return out
    items: list[Any]
    if isinstance(errors, dict) and errors and all(
        hasattr(v, "rmse_mm") or (isinstance(v, dict) and "rmse_mm" in v)
        for v in errors.values()
    ):
        items = [errors]
    elif isinstance(errors, dict):
        items = list(errors.values())
    else:
        items = list(errors)
    for per in items:
        if isinstance(per, dict) and "channels" in per:
            per = per["channels"]
        for ch, st in per.items():
            out.setdefault(ch, []).append(st)
    return out


def _pooled(stats: list[Any], kind: str) -> float:
    vals, ns = [], []
    for s in stats:
        v = _rmse(s) if kind == "rmse" else _mae(s)
        n = getattr(s, "n", None) or (s.get("n") if isinstance(s, dict) else 1) or 1
        if np.isfinite(v):
            vals.append(v)
            ns.append(n)
    if not vals:
        return float("nan")
    w = np.asarray(ns, float)
    v = np.asarray(vals)
    if kind == "rmse":
        return float(np.sqrt(np.sum(w * v * v) / np.sum(w)))
    return float(np.sum(w * v) / np.sum(w))


def proposal_rows(result: Any) -> list[tuple[str, float, float, float]]:
    """(channel, RMSE before, RMSE after, MAE after) over all recordings (frame-weighted)."""
    before = _by_channel(getattr(result, "before", None))
    after = _by_channel(getattr(result, "after", None))
    rows = []
    for ch in list(dict.fromkeys(list(before) + list(after))):
        rows.append((ch, _pooled(before.get(ch, []), "rmse"), _pooled(after.get(ch, []), "rmse"),
                     _pooled(after.get(ch, []), "mae")))
    return rows


#: the recording column of a proposal's pooled row
POOLED = "all (pooled)"


def proposal_rows_by_recording(result: Any) -> list[tuple[str, str, float, float, float]]:
    """(channel, recording, RMSE before, RMSE after, MAE after): for each fitted channel the
    pooled row first (:data:`POOLED`, frame-weighted) when there are several recordings,
    then one row per recording, so a fit that helps one recording and hurts another shows."""
    before, after = getattr(result, "before", None), getattr(result, "after", None)
    pooled = proposal_rows(result)
    if not isinstance(after, dict) or not after or not all(
            isinstance(v, dict) for v in after.values()):
        return [(ch, "", b, a, m) for ch, b, a, m in pooled]
    rows: list[tuple[str, str, float, float, float]] = []
    for ch, b, a, m in pooled:
        recs = [r for r, per in after.items() if ch in per]
        if len(recs) > 1:
            rows.append((ch, POOLED, b, a, m))
        for r in recs:
            st_b = (before or {}).get(r, {}).get(ch)
            st_a = after[r][ch]
            rows.append((ch, str(r), _rmse(st_b) if st_b is not None else float("nan"),
                         _rmse(st_a), _mae(st_a)))
    return rows


def _describe(item: Any) -> str:
    if isinstance(item, (tuple, list)):
        return " ".join(str(x) for x in item)
    if isinstance(item, dict):
        return " ".join(str(v) for v in item.values())
    for fields in (("phoneme", "channel", "name", "side"), ("phoneme", "channel", "param")):
        if all(hasattr(item, f) for f in fields[:3]):
            return " ".join(str(getattr(item, f)) for f in fields if hasattr(item, f))
    return str(item)


def proposal_warnings(result: Any) -> str:
    lines = []
    status = result.status
    msg = getattr(result, "message", "")
    if status is not Status.CONVERGED:
        lines.append(f"status: {status}" + (f" \u2014 {msg}" if msg else ""))
    at = list(getattr(result, "at_bound", None) or [])
    side = getattr(result, "bound_side", None) or {}
    if at:
        lines.append("At a bound (widen it, or fix the parameter): "
                     + "; ".join(_describe(a) + (f" ({side[a].replace('_', ' ')})"
                                                  if a in side else "") for a in at))
    corr = list(getattr(result, "correlations", None) or [])
    if corr:
        lines.append("Strongly correlated (the data cannot tell them apart): " + "; ".join(
            f"{_describe(a)} ~ {_describe(b)} (r = {r:+.2f})" for a, b, r in corr[:4]))
    un = list(getattr(result, "unmoved", None) or [])
    if un:
        lines.append("Did not move (the data may not constrain them): "
                     + "; ".join(_describe(u) for u in un[:6])
                     + (f" and {len(un) - 6} more" if len(un) > 6 else ""))
    return "\n".join(lines)


def result_summary(result: Any) -> str:
    n = getattr(result, "n_evals", None)
    el = getattr(result, "elapsed_s", None)
    seed = getattr(result, "random_seed", None)
    status = getattr(result, "status", "")
    bits = [f"Proposal ready ({status})" if status else "Proposal ready"]
    if n is not None:
        bits.append(f"{n} evaluations")
    if el is not None:
        bits.append(f"{el:.1f} s")
    if seed is not None:
        bits.append(f"random seed {seed}")
    if not getattr(result, "ok", True):
        return ", ".join(bits) + ". Nothing usable was found: see the message below."
    return ", ".join(bits) + ". The dashed purple curve is the proposal: Accept or Reject."


def _history_get(entry: Any) -> Any:
    return entry.get if isinstance(entry, dict) else (lambda k, d=None: getattr(entry, k, d))


def _history_when(entry: Any) -> str:
    get = _history_get(entry)
    when = str(get("time") or get("timestamp") or get("when") or "")
    when = when.replace("T", " ").replace("+00:00", " UTC")
    # to the minute: "2025-03-01 14:02:11 UTC" -> "2025-03-01 14:02 UTC"
    head, sep, zone = when.partition(" UTC")
    if head.count(":") == 2:
        head = head.rsplit(":", 1)[0]
    return head + sep + zone


def _history_rmse(entry: Any) -> str:
    get = _history_get(entry)
    try:
        rows_b, rows_a = _by_channel(get("before")), _by_channel(get("after"))
        parts = [f"{ch} {_pooled(rows_b.get(ch, []), 'rmse'):.2f}\u2192"
                 f"{_pooled(rows_a.get(ch, []), 'rmse'):.2f}" for ch in rows_a]
    except Exception:
        return ""
    return "RMSE " + ", ".join(parts) + " mm" if parts else ""


def history_text(entry: Any) -> str:
    """One short line per history entry (plain JSON data or an object): the decision, the
    fitted channels' RMSE before and after, when."""
    get = _history_get(entry)
    accepted = get("accepted")
    mark = ("\u2713 accepted" if accepted else
            "\u2717 rejected" if accepted is False else "\u2026 undecided")
    chans = get("channels") or get("fit_channels") or ""
    if isinstance(chans, (list, tuple)):
        chans = ", ".join(chans)
    rmse = _history_rmse(entry) or (f"channels {chans}" if chans else "")
    bits = [mark, rmse, _history_when(entry)]
    return "  ".join(b for b in bits if b)


def history_details(entry: Any) -> str:
    """Everything worth knowing about a history entry, for its tooltip."""
    get = _history_get(entry)
    lines = [history_text(entry)]
    status, msg = get("status"), get("message")
    if status:
        lines.append(f"status: {status}" + (f" \u2014 {msg}" if msg else ""))
    recs = list((get("after") or {}).keys()) if isinstance(get("after"), dict) else []
    if recs:
        lines.append("recordings: " + ", ".join(str(r) for r in recs))
    opts = get("options") or {}
    if isinstance(opts, dict):
        shown = [f"{k} {opts[k]}" for k in ("backend", "max_iter", "n_starts", "reg_lambda",
                                             "n_evals", "elapsed_s") if k in opts]
        if shown:
            lines.append("options: " + ", ".join(shown))
    seed = get("random_seed")
    if seed is not None:
        lines.append(f"random seed {seed}")
    return "\n".join(lines)


def set_session_path(session: Any, path: str | Path) -> None:
    session.path = Path(path)


def looks_like_session(path: str | Path) -> bool:
    p = Path(path)
    if p.suffix.lower() != ".json":
        return False
    try:
        with p.open("r", encoding="utf-8") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return '"schema_version"' in head or '"coartic-session"' in head
