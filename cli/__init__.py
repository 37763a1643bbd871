"""The ``hinfblocks`` command line."""
