"""``python -m saypaint.cli``: the ``saypaint`` command."""
from saypaint.cli import main

main()
