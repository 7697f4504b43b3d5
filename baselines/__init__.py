"""Victims: the privileged expert driver, the trained pixel policies and their zoo."""

from __future__ import annotations


def load_victim(name: str):
    """The zoo's victim ``name`` as a torch module (checksum verified first)."""
    # lazy: `import roadside.baselines` loads no torch
    from roadside.baselines.zoo import load_victim as _load

    return _load(name)


def list_victims() -> list[str]:
    from roadside.baselines.zoo import list_victims as _list  # lazy: as in load_victim

    return _list()
