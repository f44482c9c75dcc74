"""Relink: the recordings of a session whose data has moved, found again under a folder.

A recording is *missing* when its file is not where the session expects it. Under the
folder the user names, each is looked for by its file name and checked by the checksum the
session holds (:func:`core.session_paths.find_again`); what is found gets its new path, stored
as the session stores paths (relative to its folder where that works). Nothing is written
and nothing changes here: the caller applies the new references (one undo step in the
window).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from .errors import Progress
from .recording_refs import RecordingRef
from .session import Session
from .session_paths import find_again


def missing(session: Session) -> list[RecordingRef]:
    """The recordings whose file is not where the session expects it (moved, deleted)."""
    return [r for r in session.recordings
            if r.phones is None and not os.path.lexists(session.resolve(r))]


def relinked(session: Session, folder: str | Path, progress: Progress | None = None
             ) -> tuple[list[RecordingRef], list[str]]:
    """The :func:`missing` recordings found again under ``folder`` as new references with
    their new paths (the same ids), and one problem a recording not found. ``progress``:
    see :func:`core.session_paths.find_again` (True stops the search)."""
    lost = missing(session)
    found, problems = find_again(((r.id, r.path, r.sha256, r.labels) for r in lost), folder,
                                 progress)
    refs = []
    for r in lost:
        hit = found.get(r.id)
        if hit is not None:
            refs.append(dataclasses.replace(
                r, path=session.stored(hit.path.resolve()),
                labels=r.labels if hit.labels is None else session.stored(
                    hit.labels.resolve())))
    return refs, problems
