"""The JSON API (under /api) and its dependencies."""
