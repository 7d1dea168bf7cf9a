"""``python -m lyapforce`` runs the command-line interface."""

from lyapforce.cli import main

main()
