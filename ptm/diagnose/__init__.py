"""`ptm diagnose ...`: probes of what limits a learned part, each replacing an input or comparing with a trivial rule."""
