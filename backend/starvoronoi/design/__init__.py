"""Inverse design of periodic metamaterial cells (paper §3.5, §4)."""
