"""Shell mechanics and periodic homogenization (paper §3.3–3.5, math.md §6)."""
