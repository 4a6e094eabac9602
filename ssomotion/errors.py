"""Project exceptions.

Every error a user can cause (a bad file, a bad value) is raised as :class:`SSOMotionError`
(or a subclass) with a one-line message that names the file or value and says what was
expected. The CLI prints it on one line and exits with code 2; the viewer shows it in its
status bar.
"""

from __future__ import annotations

from pathlib import Path


class SSOMotionError(Exception):
    """A user-facing error: one line, naming the file/value and what was expected."""


class InputFileError(SSOMotionError):
    """A file is missing, unreadable, truncated or holds the wrong content."""

    def __init__(self, path: str | Path, problem: str):
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")


class ValueRangeError(SSOMotionError):
    """A value given by the user is out of range or of the wrong kind."""
