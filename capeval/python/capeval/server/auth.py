"""Who is asking: the principal every request is served as (anonymous, a team or an
admin), shared by the API, the pages and the look-ups that apply the access rules."""

from __future__ import annotations

from dataclasses import dataclass

from capeval.server.models import Role


@dataclass(frozen=True)
class Principal:
    """Who is asking: anonymous (role None), a team (with its id and name) or an admin."""

    role: Role | None = None
    team_id: int | None = None
    team_name: str | None = None
    token_prefix: str | None = None

    @property
    def is_admin(self) -> bool:
        return self.role is Role.ADMIN

    def may_see_team(self, team_id: int) -> bool:
        return self.is_admin or (self.role is Role.TEAM and self.team_id == team_id)


ANONYMOUS = Principal()
