"""``python -m puma560_dynamics``: constants, operation counts, abbreviated-model error."""

from .report import main

main()
