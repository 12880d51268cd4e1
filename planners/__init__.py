"""Path planners (pure: a snapshot in, a plan out, no I/O)."""
