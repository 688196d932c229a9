"""Side-by-side timings of meshsmooth against peer libraries (``python -m benchmarks.run``)."""
