"""Design: from a problem to its gains — the workflow, the synthesis (tune, repair), the sample-period and envelope requirements, and the envelope.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
