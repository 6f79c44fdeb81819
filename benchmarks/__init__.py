"""Benchmarks of hmcacc: scripts that measure ratios side by side in one run and print them."""
