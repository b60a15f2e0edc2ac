"""Experiments that start the suite's nodes: the paper's Table 3 sweep, and gain tuning."""
