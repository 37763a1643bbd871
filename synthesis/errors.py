"""Exceptions raised by synthesis and verification.

Both derive from :class:`RuntimeError` so that the command line reports them
as errors; their messages say what was tried and what to relax.
"""


class SynthesisError(RuntimeError):
    """A synthesis could not produce a controller meeting the specification.

    The message names the specification to relax (a bound, a margin, a band)
    or what was tried when the solver itself failed.
    """


class VerificationError(SynthesisError):
    """A controller returned by a solver failed the independent a-posteriori check."""
