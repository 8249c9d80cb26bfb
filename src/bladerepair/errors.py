"""Exceptions of bladerepair.

The command line maps them to exit codes in one place (``bladerepair.cli.main``):
:class:`InputError` is bad input (exit 2), anything else is an internal error (exit 1).
"""

from __future__ import annotations


class BladeRepairError(Exception):
    """Base class of every error raised on purpose by bladerepair."""


class InputError(BladeRepairError, ValueError):
    """Bad input: a file, an argument or a measurement that the method cannot use.

    The message is one line that names the file, the line or section, and what is wrong.
    """


class FitError(BladeRepairError):
    """A curve or surface could not be fitted to the data."""


class RegistrationError(BladeRepairError):
    """A reference could not be registered to the measured points of a section."""


class ExportError(BladeRepairError):
    """A CAD or mesh file could not be written."""
