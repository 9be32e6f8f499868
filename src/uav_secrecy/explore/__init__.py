"""Interactive scenario explorer (``uav-secrecy explore``): a local Starlette server with one static page.

The page (``static/``) holds the scenario; every edit posts it to the JSON API of :mod:`.server`, which
validates it like the CLI (:mod:`.service`) and answers with the re-optimised plan, the heat map and, from
a background process (:mod:`.bound_worker`), the certified bound. See ``docs/explorer.md``.

Importing this package does not import the web framework; :func:`create_app` does.
"""

from __future__ import annotations

__all__ = ["create_app"]


def create_app(*args, **kwargs):
    """:func:`uav_secrecy.explore.server.create_app` (imports Starlette)."""
    from .server import create_app as _create_app

    return _create_app(*args, **kwargs)
