"""``python -m sandstir ...`` is the ``sandstir`` command."""

from sandstir._cli import main

main()
