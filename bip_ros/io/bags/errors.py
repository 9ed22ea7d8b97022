"""The errors of the bag layer: one exception type for unreadable or unwritable bags, one
warning for a damaged bag read in part, and the one-line message format both use."""
from __future__ import annotations

__all__ = ['BagError', 'BagRecoveryWarning', 'one_line']


class BagError(ValueError):
    """A bag that cannot be written or read; the message is one line naming the bag or file."""


class BagRecoveryWarning(UserWarning):
    """A damaged bag was read only in part (up to its last complete chunk)."""


def one_line(exc: BaseException) -> str:
    """``exc`` as one line of at most 300 characters (for messages that name a bag)."""
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) < 300 else text[:297] + '...'
