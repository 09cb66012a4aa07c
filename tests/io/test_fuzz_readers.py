"""Fuzzing the readers (Hypothesis): for generated and mutated files, with the bundled sample as the seed,
every outcome is a valid object or an :class:`InputError` that names the file — never another exception.

Two kinds of mutation: on the text (characters replaced, inserted, deleted, the file cut short, a number
swapped for a hostile one) and on the parsed document (a node replaced by another JSON value, a key
dropped, a list emptied). A few hundred examples per reader, bounded so CI runs them every time.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from celproxy.errors import InputError
from celproxy.io.bvh import read_bvh
from celproxy.io.camera_json import read_camera
from celproxy.io.drawing_json import read_drawing
from celproxy.io.proxy_json import read_proxy

EXAMPLES = 200
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                           HealthCheck.data_too_large])

HOSTILE_NUMBERS = ["1" + "0" * 400, "1e999", "-1e999", "1e308", "1e-320", "NaN", "Infinity", "-0", "0", "-1",
                   "4294967296", "9" * 30, "1.5", "[]", "{}", "null", "true", '"x"']


@pytest.fixture(scope="module")
def seeds(tmp_path_factory, sample_dir) -> dict[str, str]:
    out = tmp_path_factory.mktemp("solved") / "out"
    r = subprocess.run([sys.executable, "-m", "celproxy.cli", "solve", str(sample_dir / "drawing.json"), "--prior",
                        str(sample_dir / "prior_walk_06_01.bvh"), "-o", str(out)], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    bvh = (sample_dir / "prior_walk_06_01.bvh").read_text()
    head, motion = bvh.split("MOTION", 1)
    short = head + "MOTION\n" + "\n".join(motion.strip().splitlines()[:12]) + "\n"
    short = re.sub(r"Frames:\s*\d+", "Frames: 10", short)
    return {"drawing": (sample_dir / "drawing.json").read_text(), "camera": (sample_dir / "camera.json").read_text(),
            "proxy": (out / "proxy.json").read_text(), "bvh": short, "frames": str(sample_dir / "frames")}


def _json_values():
    leaf = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 20, 10 ** 20),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8))
    return st.recursive(leaf, lambda c: st.one_of(st.lists(c, max_size=4), st.dictionaries(st.text(max_size=6), c,
                                                                                           max_size=4)),
                        max_leaves=12)


@st.composite
def text_mutation(draw, seed: str) -> str:
    text = seed
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["replace", "insert", "delete", "truncate", "number"]))
        i = draw(st.integers(0, max(len(text) - 1, 0)))
        if kind == "replace":
            text = text[:i] + draw(st.sampled_from(list('[]{}",:0123456789.-eE \n\tnull'))) + text[i + 1:]
        elif kind == "insert":
            text = text[:i] + draw(st.text(max_size=6)) + text[i:]
        elif kind == "delete":
            text = text[:i] + text[i + draw(st.integers(1, 20)):]
        elif kind == "truncate":
            text = text[:i]
        else:
            nums = list(re.finditer(r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?", text))
            if nums:
                m = nums[draw(st.integers(0, len(nums) - 1))]
                text = text[:m.start()] + draw(st.sampled_from(HOSTILE_NUMBERS)) + text[m.end():]
    return text


def _nodes(doc, path=()):
    yield path
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _nodes(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:3]) if len(doc) > 3 else enumerate(doc):
            yield from _nodes(v, path + (i,))


@st.composite
def tree_mutation(draw, seed: str) -> str:
    doc = json.loads(seed)
    paths = [p for p in _nodes(doc) if p]
    for _ in range(draw(st.integers(1, 3))):
        path = paths[draw(st.integers(0, len(paths) - 1))]
        node = doc
        try:
            for k in path[:-1]:
                node = node[k]
            kind = draw(st.sampled_from(["value", "drop", "empty"]))
            if kind == "drop" and isinstance(node, dict):
                node.pop(path[-1], None)
            elif kind == "empty" and isinstance(node[path[-1]], (list, dict)):
                node[path[-1]] = type(node[path[-1]])()
            else:
                node[path[-1]] = draw(_json_values())
        except (KeyError, IndexError, TypeError):
            continue
    return json.dumps(doc)


def _check(read, path: Path) -> None:
    try:
        read(path)
    except InputError as exc:
        assert exc.source is not None and str(path) in str(exc), f"an error that names no file: {exc}"


READERS = {
    "drawing": read_drawing,
    "camera": read_camera,
    "proxy": read_proxy,
}


def _write(tmp_path: Path, name: str, text: str, frames: str) -> Path:
    p = tmp_path / f"{name}.json"
    p.write_text(text, encoding="utf-8", errors="surrogatepass")
    link = tmp_path / "frames"
    if not link.exists():
        link.symlink_to(frames)
    return p


@pytest.mark.parametrize("mutation", [text_mutation, tree_mutation], ids=["text", "document"])
@pytest.mark.parametrize("name", sorted(READERS))
def test_json_readers_survive_mutations(seeds, tmp_path, name, mutation):
    @SETTINGS
    @given(data=st.data())
    def check(data):
        text = data.draw(mutation(seeds[name]))
        _check(READERS[name], _write(tmp_path, name, text, seeds["frames"]))

    check()


def test_bvh_reader_survives_mutations(seeds, tmp_path):
    @SETTINGS
    @given(data=st.data())
    def check(data):
        p = tmp_path / "clip.bvh"
        p.write_text(data.draw(text_mutation(seeds["bvh"])), encoding="utf-8", errors="surrogatepass")
        _check(read_bvh, p)

    check()


def test_the_seeds_are_valid(seeds, tmp_path):
    """The unmutated seeds read: the mutations start from valid files."""
    for name, read in READERS.items():
        read(_write(tmp_path, name, seeds[name], seeds["frames"]))
    p = tmp_path / "clip.bvh"
    p.write_text(seeds["bvh"])
    motion, _ = read_bvh(p)
    assert motion.n_frames == 10
