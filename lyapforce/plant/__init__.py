"""The plant: robot models and their catalogue, sampled bounds, proven bounds and the interval arithmetic behind them.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
