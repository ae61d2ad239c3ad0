"""CPU benchmarks of jaxreasons: run `python -m benchmarks [--quick]` from the repository root.

See docs/benchmarks.md; the full run writes benchmarks/RESULTS.md and benchmarks/scaling.png,
`--quick` a temporary folder. One module per workload in benchmarks/workloads/.
"""
