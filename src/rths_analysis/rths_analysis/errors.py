"""Every error of the analysis package, in one place."""

from __future__ import annotations

from rths_common.errors import RthsError


class BagError(RthsError):
    """A bag that cannot serve the analysis: missing, unreadable, or lacking a topic."""


class JournalError(RthsError, ValueError):
    """Not a journal of this format."""


class UnorderedJournal(Exception):  # noqa: N818 - a signal inside write_bag, never a user's error
    """A topic's stamps go back within a journal: the numpy merge's order is not the streams' (`journal_merge`)."""
