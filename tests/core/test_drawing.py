"""celproxy.core.drawing: the drawn sequence's visibility and checks."""

from __future__ import annotations

import numpy as np
import pytest

from celproxy.core.drawing import DrawnSequence


def test_drawn_sequence_visibility_and_checks():
    pts = np.array([[[10, 20], [np.nan, np.nan]], [[11, 21], [30, 40]]], float)
    seq = DrawnSequence(("pelvis", "head"), pts, (100, 80), 12)
    assert seq.visible.tolist() == [[True, False], [True, True]]
    assert seq.visibility_counts() == {"pelvis": 2, "head": 1}
    with pytest.raises(ValueError, match="unknown marker name 'nose'"):
        DrawnSequence(("nose",), np.zeros((1, 1, 2)), (10, 10), 12)
    with pytest.raises(ValueError, match="no frames"):
        DrawnSequence(("head",), np.zeros((0, 1, 2)), (10, 10), 12)

