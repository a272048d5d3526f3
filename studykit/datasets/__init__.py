"""Seeded, documented generators of the example data the repository ships (simulated study
participants, benchmark shots). They write files under ``data/``; the library never needs them."""
