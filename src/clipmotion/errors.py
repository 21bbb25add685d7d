"""Errors a user can fix: the CLI prints them as one line and exits with status 2.

Any layer may raise these (this module imports nothing of the package). Validation of
arguments, specs and configs raises ``ValueError`` with a message for people, which the
CLI treats the same way; a ``KeyError`` or any other exception is a bug and keeps its
traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input a person can fix; the message says what and where (a path, a field)."""
