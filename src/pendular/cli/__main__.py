"""``python -m pendular.cli``: the same as the ``pendular`` command."""

from pendular.cli import main

main()
