"""The derivation: the printed paper, its sympy rebuild, code generation and the generated forms — the only place equations are written.

See the architecture page of the documentation for the layers and what each owns.
"""

__all__: list[str] = []
