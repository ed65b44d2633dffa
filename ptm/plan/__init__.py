"""`ptm plan`: each stage's work, bytes, CPU-seconds and wall time under a profile, from a measured run's timings."""
