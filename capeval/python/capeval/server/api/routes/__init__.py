"""One module per resource: health, challenges (and leaderboards), submissions, admin."""
