"""Drake systems (named ports, SI units, AutoDiffXd-convertible) for hinfblocks."""
