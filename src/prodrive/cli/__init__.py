"""Command-line entry points (``prodrive ...``): argument parsing only; the work lives in the library."""
