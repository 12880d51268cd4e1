"""Situations the tools and benchmarks run the library on: planner scenarios (JSON)."""
