"""railflex: dynamic error of elastic robot arms on linear rails."""

__version__ = "0.1.0"
