"""Simulation: the Python loop, the compiled core, campaigns, the approach runs and traces.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
