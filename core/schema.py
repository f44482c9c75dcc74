"""The session file's schema versions and the chain of migrations between them."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from .recording_refs import FIT, unique_name

SCHEMA_VERSION = 3

#: what a schema-2 ``reg_lambda`` is multiplied by in schema 3: it was a price against the
#: mean squared error over the fitted frames (mm^2), and is now one in frames' worth of
#: evidence against their sum over the noise variance, which for a few sentences at 100 Hz
#: with about 1 mm of noise (some 1000 frames) pulls as hard as before
V2_LAMBDA_FRAMES = 1000.0


def _v1_to_v2(data: dict[str, Any]) -> dict[str, Any]:
    """Schema 2 gives every recording a stable id, a role and a fit span: a version-1
    session's recordings are all fitted whole, named by their file names."""
    recs, ids = [], []
    for r in data.get("recordings", []) or []:
        if isinstance(r, Mapping):
            r = dict(r)
            path = r.get("path")
            r.setdefault("id", unique_name(Path(path).name if isinstance(path, str) else "", ids))
            r.setdefault("role", FIT)
            r.setdefault("fit_span", None)
            ids.append(r["id"])
        recs.append(r)
    if "recordings" in data:
        data["recordings"] = recs
    return data


def _v2_to_v3(data: dict[str, Any]) -> dict[str, Any]:
    """Schema 3 weighs a fit's data as a sum over frames under a noise sd: the prior's
    strength ``reg_lambda`` is in frames' worth of evidence (see :data:`V2_LAMBDA_FRAMES`).
    Recordings may name their speaker (absent: each its own, as before)."""
    settings = data.get("settings")
    if isinstance(settings, Mapping):
        settings = dict(settings)
        lam = settings.get("reg_lambda")
        if isinstance(lam, (int, float)) and not isinstance(lam, bool):
            settings["reg_lambda"] = lam * V2_LAMBDA_FRAMES
        data["settings"] = settings
    return data


#: ``MIGRATIONS[v]`` turns a schema-``v`` session object into a schema-``v + 1`` one; a change
#: of the layout adds an entry here and bumps :data:`SCHEMA_VERSION`.
MIGRATIONS: dict[int, Callable[[dict[str, Any]], dict[str, Any]]] = {1: _v1_to_v2,
                                                                     2: _v2_to_v3}


def migrate(data: dict[str, Any]) -> dict[str, Any]:
    """Bring a session object of any supported schema version to :data:`SCHEMA_VERSION`."""
    version = data.get("schema_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ValueError(f"schema_version must be a positive integer, not {version!r}")
    if version > SCHEMA_VERSION:
        raise ValueError(
            f"written by a newer coartic (schema_version {version}; this one reads up to "
            f"{SCHEMA_VERSION})"
        )
    while version < SCHEMA_VERSION:
        step = MIGRATIONS.get(version)
        if step is None:
            raise ValueError(f"no migration from schema_version {version}")
        data = step(dict(data))
        version += 1
        data["schema_version"] = version
    return data


