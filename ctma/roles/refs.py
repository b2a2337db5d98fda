"""The one shape of a role chosen by id: :class:`RoleRef` (registry id, a name among its candidates, config).

A pipeline config's role entries (:class:`ctma.pipeline.RoleSpec`, which adds ``train``), a strategist's
candidates (:class:`~ctma.roles.strategist.LeaderCandidate`, :class:`~ctma.roles.strategist.FollowerCandidate`)
and the artifacts that store them (``leaders.json``, ``strategist.json``) all have it, so a role passes from one
to the other field for field.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from ctma.config import StrictModel


class RoleRef(StrictModel):
    """A role by registry id, with a name among its kind's candidates and its config fields."""

    id: str = Field(..., description="the registry id of the role")
    name: str | None = Field(None, description="a name for it among the candidates (default: the id)")
    params: dict[str, Any] = Field(default_factory=dict, description="the role's config fields")

    @property
    def label(self) -> str:
        """The name, or the id when it has none."""
        return self.name or self.id


__all__ = ["RoleRef"]
