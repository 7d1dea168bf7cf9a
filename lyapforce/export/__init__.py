"""Machine-readable documents and their schemas (report.json, and the exporters of gains and controllers).

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
