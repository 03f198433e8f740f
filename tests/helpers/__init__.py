"""Test helpers (synthetic datasets and projects)."""
