"""The analyses of the closed loop: conditions (41)-(43), linearised, sampled-data, region of attraction, polytopic, stiffness limits.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
