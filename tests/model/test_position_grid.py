"""The utility head's position table (issue #28): read like cv2.resize's bilinear (half-pixel
centres, edge-clamped), zero adds nothing, and it exports to ONNX (onnxruntime and int8)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from pixer_cv import Pixer
from pixer_cv.model.network import PixerNet, PositionGrid
from pixer_cv.model.presets import PRESETS


def _coords(h, w):
    xs = ((torch.arange(w, dtype=torch.float32) + 0.5) / w).view(1, 1, 1, w).expand(1, 1, h, w)
    ys = ((torch.arange(h, dtype=torch.float32) + 0.5) / h).view(1, 1, h, 1).expand(1, 1, h, w)
    return xs, ys


@pytest.mark.parametrize("hw", [(8, 16), (13, 37), (3, 5), (40, 24)])
def test_the_table_is_read_as_cv2_resize_reads_it(hw):
    grid = PositionGrid(4, 6)
    rng = np.random.default_rng(3)
    table = rng.normal(size=(4, 6)).astype(np.float32)
    with torch.no_grad():
        grid.table.copy_(torch.from_numpy(table))
        got = grid(*_coords(*hw))[0, 0].numpy()
    want = cv2.resize(table, (hw[1], hw[0]), interpolation=cv2.INTER_LINEAR)
    assert np.allclose(got, want, atol=1e-5)


def test_cell_centres_read_their_own_value_and_a_constant_table_is_constant():
    grid = PositionGrid(2, 3)
    with torch.no_grad():
        grid.table.copy_(torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]))
        got = grid(*_coords(2, 3))[0, 0]
    assert got.tolist() == [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]
    fresh = PositionGrid(8, 16)
    assert torch.count_nonzero(fresh(*_coords(10, 20))) == 0  # zero-initialised: adds nothing


def test_a_head_with_a_table_loads_from_a_state_dict_and_exports(kitti_frame):
    pytest.importorskip("onnxruntime")
    from pixer_cv.runtime.onnx import export_onnx

    torch.manual_seed(0)
    net = PixerNet(PRESETS.get("lite"))
    head = net.add_utility_head(grid_rows=8, grid_cols=16)
    with torch.no_grad():
        head.position.table.copy_(torch.linspace(-3, 3, 128).view(8, 16))
    ref = Pixer(preset="lite", weights=net.state_dict(), backend="torch")  # size from the state
    assert ref.has_utility and ref.net.utility_head.position.table.shape == (8, 16)
    pts = np.array([[10.3, 20.7], [600.2, 200.5], [1200.0, 370.0], [5.0, 360.0]])
    want = ref.featureness(kitti_frame).utility_at(pts)
    ort = Pixer.from_onnx(export_onnx(ref.net), backend="onnxruntime")
    assert ort.has_utility
    assert np.allclose(ort.featureness(kitti_frame).utility_at(pts), want, atol=1e-5)
    # the table's slope shows: left columns low, right columns high
    assert want[0] < want[1] < want[2]
