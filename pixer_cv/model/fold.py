"""BatchNorm folding: a network's inference copy with every Conv2d→BatchNorm2d pair as one conv
(used by the torch backend and the ONNX export; torch is imported on first use)."""
from __future__ import annotations

import copy
from typing import Any


def fold_batchnorm(model: Any) -> Any:
    """Copy of ``model`` (eval mode) with every Conv2d→BatchNorm2d pair folded into one conv."""
    from torch import nn
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    model = copy.deepcopy(model).eval()
    for module in model.modules():
        if isinstance(module, nn.Sequential):
            children = list(module.children())
            for i in range(len(children) - 1):
                conv, bn = children[i], children[i + 1]
                if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    module[i] = fuse_conv_bn_eval(conv, bn)
                    module[i + 1] = nn.Identity()
    return model
