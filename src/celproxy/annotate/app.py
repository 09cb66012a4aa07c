"""The annotate server: ``create_app(root, drawing_path, prior=None)`` → an ASGI app (Starlette).

Endpoints (all JSON unless said; errors are ``{"error", "source", "frame", "field"}``):

====================  ===============================================================================
GET  /                the page
GET  /static/...      the page's modules, styles and vendored three.js
GET  /files/PATH      a file inside the served folder (frame images, ``celproxy-out/proxy.glb``)
GET  /outside?path=P  an image or segmentation the drawing lists outside the served folder (allow-listed
                      at start-up; ``session.outside`` says which, and why any is refused)
GET  /api/session     what is open: drawing, prior, output folder, limbs, keys of the format
GET  /api/drawing     the drawing document (``celproxy.drawing`` v1, or v2 with suggestions)
PUT  /api/frames      ``{"frames": {"<i>": {"points", "boxes"}}, "overwrite": false}``: replace frames,
                      validate, save; 409 ``{"conflict": true, "reason"}`` when another program changed,
                      corrupted or deleted the file since it was loaded (``overwrite: true`` writes anyway)
POST /api/drawing/reload  read the file again; returns the document (422 when it is not a valid drawing)
POST /api/interpolate ``{"start", "end"}``: fill markers not annotated between frames where set
POST /api/scan/<i>    the limb quadrilaterals scanned from frame i's image (not saved)
POST /api/propagate   ``{"keyframes": [i, ...] | null}``: suggest every missing marker from the keyframes
                      (``celproxy propagate`` with the server's prior; default keyframes: the frames with
                      every marker), saved as ``suggested``; returns the document
POST /api/accept      ``{"frames": [i, ...]}`` or ``{"min_confidence": c}``: the suggestions confirmed
                      (moved into ``points``); returns the changed frames
GET  /api/prior       the prior's markers for the artist's view (``available: false`` and a hint without it)
GET  /api/view        the stored view ``{azimuth, elevation, source}`` or ``{"view": null}``
PUT  /api/view        store the view (the sidecar ``<drawing>.view.json``); DELETE removes it
POST /api/view/auto   the automatic view (``celproxy align``'s search)
POST /api/solve       start ``celproxy solve`` into ``<drawing folder>/celproxy-out/`` (202; 409 if running)
GET  /api/solve       the solve's state: idle, running, done, failed
GET  /api/review      the last solve reprojected: points, errors, volume outlines (``solved: false`` before)
====================  ===============================================================================
"""

from __future__ import annotations

import math
import threading
from pathlib import Path, PurePosixPath

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from ..core.markers import LIMBS, MARKER_PARENT
from ..errors import InputError
from ..io.atomic import atomic_write_json
from ..io.jsonfile import load_json, parse_json
from .document import DiskConflict, DrawingStore, check_view, view_sidecar
from .guard import Guard
from .paths import OutsideRoot, listed_outside, relative_to_root, resolve_inside
from .review import prior_payload, review_payload, scan_frame
from .solver import SolveJob, solve_work

__all__ = ["create_app", "MAX_BODY", "OUTPUT_DIR", "STATIC"]

STATIC = Path(__file__).parent / "static"
#: the largest request body accepted (bytes); a drawing's frame edit is a few kilobytes
MAX_BODY = 1 << 20
#: the solve's output folder, inside the drawing's folder
OUTPUT_DIR = "celproxy-out"


class BadRequest(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


async def _json(request: Request):
    body = await request.body()
    if not body:
        return None
    try:
        data = parse_json(body, source="request body")
    except InputError as exc:
        raise BadRequest(400, str(exc)) from None
    _finite(data)
    return data


def _finite(data) -> None:
    """Refuse a request whose numbers are not finite (NaN, Infinity, 1e999): 400, before any handler."""
    stack = [data]
    while stack:
        v = stack.pop()
        if isinstance(v, float) and not math.isfinite(v):
            raise BadRequest(400, f"{v} is not a number JSON allows")
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)


def _error(exc: InputError, status: int = 422) -> JSONResponse:
    return JSONResponse({"error": str(exc), "message": exc.message, "source": exc.source, "frame": exc.frame,
                         "field": exc.field}, status_code=status)


def create_app(root: Path, drawing_path: Path, prior: Path | None = None, *, fps: float = 24.0,
               markers: list[str] | None = None, max_body: int = MAX_BODY) -> Guard:
    """The app over ``drawing_path`` (inside ``root``), with an optional BVH motion ``prior``.

    ``fps`` and ``markers`` apply when ``drawing_path`` does not exist yet: it is created over the
    images of its folder on the first save. Raises InputError for a bad drawing or folder.
    """
    root = Path(root).resolve()
    drawing_path = Path(drawing_path).absolute()
    if relative_to_root(root, drawing_path.parent) is None:
        raise InputError("the drawing must lie inside the served folder", source=str(drawing_path))
    store = DrawingStore.open(drawing_path, fps=fps, markers=markers)
    outside = listed_outside(root, drawing_path.parent, store.document())  # the allow-list, resolved once
    out_dir = drawing_path.parent / OUTPUT_DIR
    sidecar = view_sidecar(drawing_path)
    job = SolveJob()
    prior = None if prior is None else Path(prior).absolute()
    cache: dict = {}
    cache_lock = threading.Lock()

    def handle(fn):
        async def endpoint(request: Request):
            try:
                return await fn(request)
            except InputError as exc:
                return _error(exc)
            except OutsideRoot:
                return JSONResponse({"error": "path refused: only files inside the served folder are served"},
                                    status_code=403)
            except BadRequest as exc:
                return JSONResponse({"error": exc.message}, status_code=exc.status)
            except DiskConflict as exc:
                return JSONResponse({"error": str(exc), "conflict": True, "reason": exc.reason, "source": exc.source},
                                    status_code=409)
        return endpoint

    async def index(request: Request):
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def files(request: Request):
        if not PurePosixPath(request.path_params["path"]).parts:
            raise BadRequest(400, "no file named: expected /files/PATH")
        path = resolve_inside(root, request.path_params["path"])
        if not path.is_file():
            return JSONResponse({"error": "not found"}, status_code=404)
        return FileResponse(path, headers={"Cache-Control": "no-cache"})

    async def outside_file(request: Request):
        listed = request.query_params.get("path", "")
        if listed not in outside:
            return JSONResponse({"error": "path refused: not a file the drawing lists outside the served folder"},
                                status_code=403)
        path, why = outside[listed]
        if path is None or not path.is_file():
            return JSONResponse({"error": f"{listed}: {why or 'no such file'}"}, status_code=404)
        return FileResponse(path, headers={"Cache-Control": "no-cache"})

    async def session(request: Request):
        return JSONResponse({
            "drawing": relative_to_root(root, drawing_path),
            "drawing_exists": store.exists,
            "folder": root.name,
            "prior": None if prior is None else prior.name,
            "output": relative_to_root(root, out_dir),
            "view_file": relative_to_root(root, sidecar),
            "parents": MARKER_PARENT,
            "limbs": [{"name": lb.name, "start": lb.start, "end": lb.end} for lb in LIMBS],
            "max_body": max_body,
            "outside": {k: why for k, (_, why) in outside.items()},
        })

    async def get_drawing(request: Request):
        return JSONResponse(store.document(), headers={"Cache-Control": "no-store"})

    def _frames_body(body) -> dict[int, dict]:
        if isinstance(body, dict) and not isinstance(body.get("overwrite", False), bool):
            raise InputError("expected true or false", source=store.source, field="overwrite")
        if not isinstance(body, dict) or not isinstance(body.get("frames"), dict):
            raise InputError('expected {"frames": {"<index>": {"points": ..., "boxes": ...}}}', source=store.source,
                             field="frames")
        out = {}
        for k, v in body["frames"].items():
            try:
                out[int(k)] = v
            except ValueError:
                raise InputError(f"frame index {k!r} is not a whole number", source=store.source, field="frames") from None
        return out

    async def put_frames(request: Request):
        body = await _json(request)
        edits = _frames_body(body)
        saved = await _threaded(store.put_frames, edits, body.get("overwrite", False))
        return JSONResponse({"frames": {str(i): f for i, f in saved.items()}})

    async def reload_drawing(request: Request):
        return JSONResponse(await _threaded(store.reload), headers={"Cache-Control": "no-store"})

    async def interpolate(request: Request):
        body = await _json(request)
        if not isinstance(body, dict):
            raise InputError('expected {"start": frame, "end": frame}', source=store.source, field="frames")
        changed = await _threaded(store.interpolate, body.get("start"), body.get("end"))
        return JSONResponse({"frames": {str(i): f for i, f in changed.items()}})

    async def scan(request: Request):
        index = int(request.path_params["index"])
        result = await _threaded(scan_frame, store.document(), drawing_path.parent, index, source=store.source)
        return JSONResponse(result)

    def _prior() -> dict:
        with cache_lock:
            if "prior" not in cache:
                cache["prior"] = prior_payload(prior)
            return cache["prior"]

    async def get_prior(request: Request):
        if prior is None:
            return JSONResponse({"available": False,
                                 "message": "No motion prior: start with `celproxy annotate ... --prior CLIP.bvh` "
                                            "to see it here and set the artist's view."})
        return JSONResponse({"available": True, **await _threaded(_prior)})

    def _stored_view() -> dict | None:
        if not sidecar.exists():
            return None
        return check_view(load_json(sidecar), source=str(sidecar))

    async def get_view(request: Request):
        return JSONResponse({"view": _stored_view()})

    async def put_view(request: Request):
        view = check_view(await _json(request), source=str(sidecar))
        atomic_write_json(sidecar, view)
        return JSONResponse({"view": view})

    async def delete_view(request: Request):
        sidecar.unlink(missing_ok=True)
        return JSONResponse({"view": None})

    def _auto_view() -> dict:
        from ..commands.align import run_align
        from ..io.alignment_json import view_to_dict

        if not store.exists:
            store.save()
        run = run_align(drawing_path, prior)
        al = run.alignment
        d = view_to_dict(al, run.relative_view)
        d.update(azimuth=run.relative_view[0], elevation=run.relative_view[1], world_azimuth=al.view[0],
                 source="searched",
                 prior_frames=(al.warp.prior_frames + run.first_frame).tolist())
        return d

    async def auto_view(request: Request):
        if prior is None:
            raise InputError("the automatic view needs a motion prior: start with --prior CLIP.bvh", field="prior")
        return JSONResponse(await _threaded(_auto_view))

    async def post_solve(request: Request):
        if prior is None:
            raise InputError("the solve needs a motion prior: start with --prior CLIP.bvh", field="prior")
        if not store.exists:
            store.save()
        view = _stored_view()
        given = None if view is None or view["source"] != "manual" else (view["azimuth"], view["elevation"])
        if not job.start(solve_work(drawing_path, prior, out_dir, given, job)):
            return JSONResponse({**job.status(), "error": "a solve is running; wait for it to end (GET /api/solve)"},
                                status_code=409)
        return JSONResponse(job.status(), status_code=202)

    async def get_solve(request: Request):
        return JSONResponse(job.status())

    def _clip():
        from ..io.mocap import read_clip

        with cache_lock:
            if "clip" not in cache:
                cache["clip"] = read_clip(prior)
            return cache["clip"]

    async def post_propagate(request: Request):
        body = await _json(request)
        keys = body.get("keyframes") if isinstance(body, dict) else None
        if keys is not None and not (isinstance(keys, list) and all(isinstance(k, int) for k in keys)):
            raise InputError("expected a list of frame numbers or null", source=store.source, field="keyframes")
        if not store.exists:
            store.save()
        doc = await _threaded(lambda: store.propagate(None if prior is None else _clip(), keys))
        return JSONResponse(doc, headers={"Cache-Control": "no-store"})

    async def post_accept(request: Request):
        body = await _json(request)
        if not isinstance(body, dict) or ("frames" not in body and "min_confidence" not in body):
            raise InputError('expected {"frames": [i, ...]} or {"min_confidence": c}', source=store.source, field="frames")
        frames = body.get("frames")
        if frames is not None and not isinstance(frames, list):
            raise InputError("expected a list of frame numbers", source=store.source, field="frames")
        changed = await _threaded(store.accept, frames, body.get("min_confidence"))
        return JSONResponse({"frames": {str(i): f for i, f in changed.items()}})

    async def get_review(request: Request):
        try:
            return JSONResponse({"solved": True, **await _threaded(review_payload, out_dir, store.document())})
        except FileNotFoundError:
            return JSONResponse({"solved": False, "message": "no solve yet: run the solve first"})

    routes = [
        Route("/", index),
        Route("/files/{path:path}", handle(files)),
        Route("/outside", handle(outside_file)),
        Route("/api/session", handle(session)),
        Route("/api/drawing", handle(get_drawing)),
        Route("/api/frames", handle(put_frames), methods=["PUT"]),
        Route("/api/drawing/reload", handle(reload_drawing), methods=["POST"]),
        Route("/api/interpolate", handle(interpolate), methods=["POST"]),
        Route("/api/scan/{index:int}", handle(scan), methods=["POST"]),
        Route("/api/propagate", handle(post_propagate), methods=["POST"]),
        Route("/api/accept", handle(post_accept), methods=["POST"]),
        Route("/api/prior", handle(get_prior)),
        Route("/api/view", handle(get_view), methods=["GET"]),
        Route("/api/view", handle(put_view), methods=["PUT"]),
        Route("/api/view", handle(delete_view), methods=["DELETE"]),
        Route("/api/view/auto", handle(auto_view), methods=["POST"]),
        Route("/api/solve", handle(post_solve), methods=["POST"]),
        Route("/api/solve", handle(get_solve), methods=["GET"]),
        Route("/api/review", handle(get_review)),
        Mount("/static", app=StaticFiles(directory=STATIC), name="static"),
    ]
    app = Starlette(routes=routes)
    app.state.store = store
    app.state.solve = job
    app.state.output = out_dir
    guarded = Guard(app, max_body=max_body)
    guarded.state = app.state
    return guarded


async def _threaded(fn, *args, **kw):
    from starlette.concurrency import run_in_threadpool

    return await run_in_threadpool(fn, *args, **kw)


