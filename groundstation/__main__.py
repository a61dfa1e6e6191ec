"""`python -m groundstation`: the same as the `groundstation` command."""

from groundstation.cli import entrypoint

entrypoint()
