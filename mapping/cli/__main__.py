"""``python -m mapping.cli``: the ``semmap`` command line."""

from mapping.cli import main

main()
