"""``python -m celproxy.annotate``: the same command as ``celproxy annotate``."""

from .cli import annotate

if __name__ == "__main__":
    annotate(prog_name="python -m celproxy.annotate")
