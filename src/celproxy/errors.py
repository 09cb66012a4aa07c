"""Exceptions raised by celproxy.

Every problem with a user's input is an :class:`InputError` that names where it is (the file, the
line or frame, the field) and what was expected. The CLI prints it as one line and exits with code 2.
"""

from __future__ import annotations

__all__ = ["CelproxyError", "InputError", "EstimationError", "Interrupted", "BlenderError", "VideoUnavailable",
           "OutsideRoot", "describe_error"]


class CelproxyError(Exception):
    """Base class of every error celproxy raises on purpose."""


class InputError(CelproxyError, ValueError):
    """Bad input: a file, a field or a value that is not what celproxy expects.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    source : str, optional
        The file (or other source) the input came from.
    line : int, optional
        1-based line number in ``source``.
    frame : int, optional
        0-based frame index the problem is in.
    field : str, optional
        The field, key or marker concerned.
    """

    def __init__(
        self,
        message: str,
        *,
        source: str | None = None,
        line: int | None = None,
        frame: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.source = None if source is None else str(source)
        self.line = line
        self.frame = frame
        self.field = field
        super().__init__(str(self))

    def where(self) -> str:
        parts = []
        if self.source is not None:
            parts.append(self.source if self.line is None else f"{self.source}:{self.line}")
        elif self.line is not None:
            parts.append(f"line {self.line}")
        if self.frame is not None:
            parts.append(f"frame {self.frame}")
        if self.field is not None:
            parts.append(f"field '{self.field}'")
        return ": ".join(parts)

    def with_context(self, **context) -> InputError:
        """A copy with missing context filled in (existing context wins)."""
        kw = dict(source=self.source, line=self.line, frame=self.frame, field=self.field)
        for key, value in context.items():
            if kw.get(key) is None:
                kw[key] = value
        return InputError(self.message, **kw)

    def __str__(self) -> str:
        where = self.where()
        return f"{where}: {self.message}" if where else self.message


class EstimationError(CelproxyError):
    """A numeric step that could not produce a trustworthy result; the message says why."""


class Interrupted(BaseException):
    """The run was stopped by a signal (SIGINT or SIGTERM); raised from the CLI's signal handler so that
    every ``finally`` and ``except BaseException`` clean-up runs. Not an ``Exception``: nothing swallows it.

    Parameters
    ----------
    signum : int
        The signal's number; the CLI exits with 128 + ``signum`` (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, signum: int) -> None:
        import signal

        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @classmethod
    def raise_for(cls, signum: int, _frame=None) -> None:
        """A signal handler: raise :class:`Interrupted` for ``signum``."""
        raise cls(signum)


class BlenderError(CelproxyError, RuntimeError):
    """The Blender subprocess failed (its exit status and stderr are in the message)."""


class VideoUnavailable(CelproxyError):
    """The video kind asked for cannot be written here (no ffmpeg); the message says why."""


class OutsideRoot(ValueError):
    """A requested path that would leave the served folder (``..``, absolute, a link out of it)."""


def describe_error(exc: BaseException) -> str:
    """The message of a celproxy error, or of an OS error with the file it concerns (one line's text)."""
    if isinstance(exc, CelproxyError):
        return str(exc)
    files = [f for f in (getattr(exc, "filename", None), getattr(exc, "filename2", None)) if f]
    what = getattr(exc, "strerror", None) or str(exc)
    return f"{' -> '.join(map(str, files))}: {what}" if files else f"{type(exc).__name__}: {what}"
