"""What the calibration's steps share: the progress callback."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress", "no_progress"]

#: A callback that receives one line of progress text.
Progress = Callable[[str], None]


def no_progress(_: str) -> None:
    """A :data:`Progress` callback that ignores its line.

    Parameters
    ----------
    _
        The line of text.
    """
    return None
