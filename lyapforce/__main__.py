"""``python -m lyapforce`` runs the command-line interface."""

from .cli import main

main()
