"""Presentation helpers shared by the report and the CLI: sentences and figures. Nothing below this layer imports it.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
