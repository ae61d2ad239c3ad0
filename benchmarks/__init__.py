"""CPU benchmarks of jaxreasons: run `python -m benchmarks [--quick]` from the repository root.

See docs/benchmarks.md; results go to benchmarks/RESULTS.md and benchmarks/scaling.png.
"""
