"""The `groundstation` subcommands, one module each (or per pair): parsers and runners.
The parser and the dispatch are `groundstation.cli`."""
