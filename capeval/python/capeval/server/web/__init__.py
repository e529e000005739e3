"""Server-rendered pages (Jinja2) over the same look-ups as the API."""
