"""Independent reference models used by the tests and the benchmark (no project imports)."""
