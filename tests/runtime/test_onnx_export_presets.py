"""Every preset exports to ONNX and runs on the default backend (issue #47: silk-vgg4's valid
convolutions needed a larger trace input than 8 × 12)."""
import numpy as np
import pytest

from pixer_cv.model.presets import PRESETS


@pytest.mark.parametrize("preset", sorted(PRESETS.names()) if hasattr(PRESETS, "names") else ["lite"])
def test_every_preset_exports_and_runs_under_onnxruntime(preset):
    pytest.importorskip("onnxruntime")
    import torch

    from pixer_cv import Pixer

    torch.manual_seed(0)
    p = Pixer(preset=preset.lower())
    assert p.backend_name.startswith("onnxruntime")
    img = (np.arange(40 * 56, dtype=np.float32).reshape(40, 56) % 251) / 250.0
    f = p.featureness(img)
    assert f.prob.shape == (40, 56) and f.uncertainty.shape == (40, 56)
    assert np.isfinite(f.prob).all() and np.isfinite(f.uncertainty).all()
    ref = Pixer(preset=preset.lower(), weights=p.net.state_dict(), backend="torch").featureness(img)
    assert np.abs(ref.prob - f.prob).max() < 1e-3
