"""Speed benchmarks: each measures ssomotion and its reference side by side in one run."""
