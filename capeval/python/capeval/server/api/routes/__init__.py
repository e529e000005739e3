"""One module per resource: health, challenges (and leaderboards), submissions, caption
campaigns, admin."""
