"""The numerical core of hinfblocks: plants, LMI synthesis and solver-independent verification.

Nothing here imports Drake or the simulation side; :mod:`hinfblocks.blocks`
and :mod:`hinfblocks.diagrams` build on it.
"""
