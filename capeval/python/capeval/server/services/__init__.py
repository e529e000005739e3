"""What the server does with its data: submissions, scoring, leaderboards, reference
sets, organisers' commands, caption collection campaigns."""
