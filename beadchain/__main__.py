"""``python -m beadchain``: the same command line as ``beadchain``."""
from .cli import main

if __name__ == "__main__":  # pragma: no cover
    main(prog_name="beadchain")
