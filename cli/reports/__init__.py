"""The ``reproduce`` reports (Markdown, JSON, PNG) and the figures the commands draw."""
