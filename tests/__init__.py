"""The test suite (a package, so that benchmarks can import its helpers)."""
