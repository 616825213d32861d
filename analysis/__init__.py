"""asv results -> one tidy pandas frame -> the thesis's tables, figures and comparisons."""
