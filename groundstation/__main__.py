"""`python -m groundstation`: the same as the `groundstation` command."""

from groundstation.cli import entrypoint

if __name__ == "__main__":
    entrypoint()
