"""The errors of ``controllers`` (a bottom layer with its own errors), in a module with no
import, so that the application can name them without loading NumPy."""

from __future__ import annotations


class ParameterFileError(ValueError):
    """A WSM parameter file that cannot be read or whose content is wrong (the message
    names the file and every problem). ``controllers`` is a bottom layer with its own
    errors; the application reports this one as invalid input (``atvsim.cli``)."""
