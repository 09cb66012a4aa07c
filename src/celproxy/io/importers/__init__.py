"""Importers: keypoints annotated with other tools → a celproxy :class:`DrawnSequence`.

Each importer is ``import_X(src, *, fps=None, image_size=None, ...) -> ImportResult`` and is listed
in :data:`IMPORTERS` under the name the CLI uses:

- ``"coco"``: COCO keypoints JSON (CVAT's export) — :mod:`.coco`
- ``"label-studio"``: Label Studio's JSON and JSON-MIN exports of a keypoint project — :mod:`.label_studio`
- ``"cvat-video"``: CVAT for video 1.1 XML — :mod:`.cvat_video`
- ``"openpose"``: OpenPose ``*_keypoints.json`` files (BODY_25, BODY_25B, COCO-18) — :mod:`.openpose`
- ``"charactergan"``: CharacterGAN ``keypoints.csv`` — :mod:`.charactergan`
- ``"animated-drawings"``: AnimatedDrawings ``char_cfg.yaml`` — :mod:`.animated_drawings`

An importer keeps only the markers its source annotates (it invents no pelvis from the hips, no
neck from the shoulders), reports the source's keypoint names that map to no canonical marker in
``unmapped``, and returns image paths as absolute strings. The image size comes from the image
files when they exist, else from the source's own fields, else from ``image_size``.
"""


from __future__ import annotations

from collections.abc import Callable

from ._common import ImportResult

__all__ = ["ImportResult", "IMPORTERS", "import_coco", "import_openpose", "import_charactergan", "import_animated_drawings",
           "import_cvat_video", "import_label_studio"]
from .animated_drawings import import_animated_drawings
from .charactergan import import_charactergan
from .coco import import_coco
from .cvat_video import import_cvat_video
from .label_studio import import_label_studio
from .openpose import import_openpose

#: Importer by format name (the CLI's ``celproxy import FORMAT``).
IMPORTERS: dict[str, Callable[..., ImportResult]] = {
    "coco": import_coco,
    "openpose": import_openpose,
    "charactergan": import_charactergan,
    "animated-drawings": import_animated_drawings,
    "cvat-video": import_cvat_video,
    "label-studio": import_label_studio,
}

