"""The capeval evaluation server (install with the `capeval[server]` extra).

Challenges with splits and private reference sets, teams with API tokens, submissions
scored by the library's metrics, leaderboards; caption collection campaigns whose
captions become reference sets with a human baseline. See docs/capeval.md ("Evaluation server").

Layout: `models.py` (the SQLAlchemy 2 schema and the submission lifecycle),
`tokens.py` (API tokens, stored hashed), `core/db.py` (engines, sessions, migrations),
`alembic/` (the migrations, from the first table on).
"""
