"""Speed and memory measurements: figures and ratios against a baseline run in the same process."""
