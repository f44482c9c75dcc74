"""Errors a user can act on: each names the file (where there is one) and the problem."""

from __future__ import annotations

from pathlib import Path


class UserError(Exception):
    """A problem with the user's input, reported as one line (no traceback)."""

    def __init__(self, message: str, path: str | Path | None = None):
        self.path = None if path is None else str(path)
        super().__init__(f"{self.path}: {message}" if self.path else message)
        self.message = message


class FormatError(UserError):
    """A file that cannot be read as the format it claims (or any format we know)."""
