"""``celproxy annotate``: the click command (registered into ``celproxy.cli.main``; also ``python -m celproxy.annotate``)."""

from __future__ import annotations

import socket
import sys
from pathlib import Path

import click

from ..errors import CelproxyError, InputError

__all__ = ["annotate", "resolve_target"]

DEFAULT_PORT = 8765


def resolve_target(target: Path) -> tuple[Path, Path]:
    """(the served folder, the drawing file) for ``FRAMES_DIR`` or ``DRAWING.json``."""
    target = Path(target)
    if target.is_dir():
        return target.resolve(), target.resolve() / "drawing.json"
    if target.suffix.lower() == ".json":
        if not target.exists():
            raise InputError("file does not exist; give a drawing file or a folder of frame images", source=str(target))
        return target.resolve().parent, target.resolve()
    raise InputError("expected a folder of frame images (PNG/JPG) or a celproxy.drawing .json file", source=str(target))


@click.command("annotate")
@click.argument("target", type=click.Path(path_type=Path), metavar="FRAMES_DIR_OR_DRAWING.json")
@click.option("--prior", "prior", type=click.Path(path_type=Path, dir_okay=False),
              help="A BVH motion prior: shown in the artist's view and used by the solve.")
@click.option("--port", type=click.IntRange(0, 65535), default=DEFAULT_PORT, show_default=True,
              help="Port on 127.0.0.1 (0: any free port).")
@click.option("--no-browser", is_flag=True, help="Do not open a web browser.")
@click.option("--fps", type=click.FloatRange(min=0, min_open=True), default=24.0, show_default=True,
              help="Frame rate of a new drawing (a folder without drawing.json).")
@click.option("--markers", "markers", metavar="A,B,...",
              help="Markers of a new drawing, a comma list of canonical names (default: all 21).")
@click.pass_context
def annotate(ctx: click.Context, target: Path, prior: Path | None, port: int, no_browser: bool, fps: float,
             markers: str | None) -> None:
    """Mark the drawn frames in a local web page, set the artist's view and review the solve.

    FRAMES_DIR_OR_DRAWING.json: a folder of frame images (its drawing.json is created on the first
    save) or a drawing file. Serves http://127.0.0.1:PORT/ (loopback only) until Ctrl+C; every edit is
    saved at once, atomically. Keys and endpoints: docs/annotate.md.
    """
    import uvicorn

    from .app import create_app
    from .document import parse_markers

    try:
        root, drawing = resolve_target(target)
        if prior is not None and not prior.is_file():
            raise InputError("file does not exist", source=str(prior), field="prior")
        app = create_app(root, drawing, prior, fps=fps, markers=parse_markers(markers))
    except CelproxyError as exc:
        click.echo(f"error: {exc}", err=True)
        ctx.exit(2)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as exc:
        sock.close()
        click.echo(f"error: port {port} on 127.0.0.1: {exc.strerror}; choose another with --port", err=True)
        ctx.exit(2)
    sock.listen(128)
    url = f"http://127.0.0.1:{sock.getsockname()[1]}/"
    click.echo(f"celproxy annotate: {drawing} at {url}  (Ctrl+C to stop)")
    sys.stdout.flush()
    if not no_browser:
        import webbrowser

        webbrowser.open(url)
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off")
    try:
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        sock.close()
