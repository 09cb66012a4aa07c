"""``celproxy annotate``: a local web app to mark a drawn sequence, set the artist's view and review a solve.

The server (:func:`create_app`) holds one ``celproxy.drawing`` file and serves the page under
``static/`` (plain ES modules, three.js vendored under ``static/vendor/three``). It binds to the
loopback interface only, serves files only from the folder it was started on, and writes only the
drawing file, its view sidecar (``<drawing>.view.json``) and the solve's output folder
(``<drawing folder>/celproxy-out/``). See ``docs/annotate.md``.
"""

from __future__ import annotations

from .app import create_app

__all__ = ["create_app"]
