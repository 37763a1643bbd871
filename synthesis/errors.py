"""Exceptions raised by synthesis and verification.

All derive from :class:`RuntimeError` so that the command line reports them
as errors; their messages say what was tried and what to relax.
"""


class SynthesisError(RuntimeError):
    """A synthesis could not produce a controller meeting the specification.

    The message names the specification to relax (a bound, a margin, a band)
    or what was tried when the solver itself failed.
    """


class SolverFault(SynthesisError):
    """Every solver tried on an LMI raised (an exception or a panic) instead of returning a status.

    Raised by :func:`hinfblocks.synthesis.lmi.sdp.solve`; the message names the
    problem and each solver's error.

    Attributes
    ----------
    errors : tuple of str
        ``"solver: ExceptionType: message"`` for each attempt.
    """

    def __init__(self, message: str, errors: tuple[str, ...]):
        super().__init__(message)
        self.errors = errors


class VerificationError(SynthesisError):
    """A controller returned by a solver failed the independent a-posteriori check."""


__all__ = ["SynthesisError", "VerificationError", "SolverFault"]
