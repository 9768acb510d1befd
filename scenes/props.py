"""Litter and obstacle props built from MJCF templates (``assets/templates``).

Each prop is a composer ``Entity`` whose model is named ``litter_<i>`` / ``obstacle_<i>``,
so once attached its frame body is ``litter_<i>/`` and its geoms ``litter_<i>/shape``...:
every litter object and obstacle is a body whose name contains ``litter`` / ``obstacle``.
The prop's origin stands on the ground at the object's centre.
"""
from __future__ import annotations

from pathlib import Path

from dm_control import composer, mjcf

PROP_KINDS = ("litter", "obstacle")


class Prop(composer.Entity):
    """One litter object or obstacle, loaded from a template file."""

    def _build(self, template: str | Path, kind: str, index: int) -> None:  # noqa: D417
        """Args: template: MJCF file with a geom named ``shape``; kind: "litter" or
        "obstacle"; index: the number in the model name ``<kind>_<index>``."""
        if kind not in PROP_KINDS:
            raise ValueError(f"kind={kind!r}: must be one of {PROP_KINDS}")
        self._kind = kind
        self._mjcf_root = mjcf.from_path(str(template))
        self._mjcf_root.model = f"{kind}_{index}"

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self._mjcf_root

    @property
    def kind(self) -> str:
        """"litter" or "obstacle"."""
        return self._kind

    @property
    def geoms(self) -> list:
        """All geoms of the prop (the ones tested for intersections with the avatar)."""
        return self._mjcf_root.find_all("geom")


class PropPool:
    """Reusable props of one kind: ``take(n)`` returns n props, building more as needed."""

    def __init__(self, template: str | Path, kind: str) -> None:
        self._template = template
        self._kind = kind
        self._props: list[Prop] = []

    def take(self, n: int) -> list[Prop]:
        while len(self._props) < n:
            self._props.append(Prop(self._template, self._kind, len(self._props)))
        return self._props[:n]
