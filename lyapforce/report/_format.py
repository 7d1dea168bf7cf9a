"""Number formatting of the HTML and PDF renderers: the package's one formatter,
:mod:`lyapforce.presentation.format`, in its typographic style, so that reports and the command line
print the same digits by the same rule."""

from __future__ import annotations

from lyapforce.presentation.format import sensor_text
from lyapforce.runtime.numfmt import MINUS, fmt, fmt_interval, fmt_vec

__all__ = ["fmt", "fmt_vec", "fmt_interval", "MINUS", "sensor_text"]
