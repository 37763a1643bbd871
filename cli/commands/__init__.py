"""The ``sea`` and ``arm`` subcommands: each parses its flags, calls the engine, formats."""
