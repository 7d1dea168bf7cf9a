"""Runtime services every layer may use: atomic files, progress bars, Ctrl-C, worker pools, work caps, the disk cache, number formatting.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
