"""tlsmc: the two-level gain-learning nonlinear sliding mode controller."""

from tlsmc._tlsmc import __version__

__all__ = ["__version__"]
