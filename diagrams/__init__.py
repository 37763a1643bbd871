"""Factory functions that wire :mod:`hinfblocks.blocks` into closed loops and simulate them."""
