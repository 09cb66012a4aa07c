"""``python -m celproxy``: the same as the ``celproxy`` command."""

from .cli import main

main(prog_name="celproxy")
