"""What the server does with its data: scoring submissions (more to come)."""
