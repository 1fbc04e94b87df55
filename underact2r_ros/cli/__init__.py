"""Command-line tools: simulate, identify, plots."""
