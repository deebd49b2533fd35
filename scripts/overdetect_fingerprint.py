"""Fingerprints of over-detection's outputs, to show a refactor changes nothing (issue #36).

    python scripts/overdetect_fingerprint.py OUT.json     # then diff two OUT.json files

Per detector (the count tables' seven) and frame (the bundled sample, KITTI 00, the desk and
7-Scenes, evenly spaced), a digest of: the wrapped detector's ``detectAndCompute`` (PIXER's
policy with the shipped model, wrap()'s no-network default, and a calibrated model's widening
policy), the controls' candidates
(``eval.table.control_detector``: keypoints, descriptors, bare count) and the wrapped ``detect``.
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np


def digest(kps, des=None, extra=None) -> str:
    h = hashlib.blake2b(digest_size=8)
    for k in kps:
        h.update(np.array([k.pt[0], k.pt[1], k.size, k.angle, k.response, k.octave], np.float64).tobytes())
    if des is not None:
        h.update(np.ascontiguousarray(des).tobytes())
    if extra is not None:
        h.update(repr(extra).encode())
    return h.hexdigest()


def main(out: str) -> int:
    import pixer_cv
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.eval.table import control_detector, default_make_detector

    root = Path(__file__).resolve().parents[1]
    shared = root.parent / "shared" / "data"
    seqs = [("sample", 5)] + [(str(shared / n), s) for n, s in (("kitti_00_first200", 40),
                                                                  ("vamr_checkerboard_desk", 100),
                                                                  ("7scenes_redkitchen_1000", 200))
                              if (shared / n).is_dir()]
    calibrated = root / "results" / "calibration" / "kitti" / "calibrated.pt"
    model = pixer_cv.Pixer.from_pretrained()
    res = {}
    for path, step in seqs:
        seq = load_sequence(path).every(step)
        for name in ("ORB", "SIFT", "BRISK", "FAST", "GFTT", "FAST25", "ORB_FT2"):
            if name not in features.available():
                continue
            wrapped = pixer_cv.wrap(features.create(name), model=model)  # a model: PIXER's choice
            default = pixer_cv.wrap(features.create(name))  # wrap()'s default (issue #46): no network
            widened = pixer_cv.wrap(features.create(name), weights=calibrated) if calibrated.is_file() else None
            cands = control_detector(default_make_detector, name)(name, True)
            describes = name != "FAST25"  # the KLT client's FAST has no descriptor
            for i in range(len(seq)):
                img = seq.image(i)
                key = f"{seq.name}/{name}/{i}"
                res[key + "/wrapped-detect"] = digest(wrapped.detect(img))
                res[key + "/default-detect"] = digest(default.detect(img))
                k = cands.detect(img)
                res[key + "/candidates-detect"] = digest(k, None, cands.last_n_bare)
                if describes:
                    k, d = wrapped.detectAndCompute(img, None)
                    res[key + "/wrapped"] = digest(k, d)
                    k, d = default.detectAndCompute(img, None)
                    res[key + "/default"] = digest(k, d)
                    k, d = cands.detectAndCompute(img, None)
                    res[key + "/candidates"] = digest(k, d, cands.last_n_bare)
                if widened is not None:
                    k, d = widened.detectAndCompute(img, None) if describes else (widened.detect(img), None)
                    res[key + "/widened"] = digest(k, d)
    Path(out).write_text(json.dumps(res, indent=0, sort_keys=True) + "\n")
    print(f"{len(res)} fingerprints -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
