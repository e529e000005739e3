"""Server infrastructure: database engines, sessions and migrations."""
