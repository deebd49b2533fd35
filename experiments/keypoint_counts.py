"""What ``wrap()`` does to keypoint counts: per detector on the bundled sample (35 KITTI frames),
the bare detector, ``wrap(det)`` (the default) and ``wrap(det, policy="spread:0.5,pool=1")``
(the paper's fewer-keypoints mode), per frame.

    python experiments/keypoint_counts.py > results/keypoint_counts.md

Columns: mean count per frame; the worst per-frame ratio wrapped / bare (the count contract is
±5 %); the share of the default's keypoints that the bare detector did not return (PIXER's
replacements from the over-detected candidates); the candidates per frame; the lever moved.
"""
from __future__ import annotations

import sys

import numpy as np

ROWS = (("ORB", "detectAndCompute"), ("SIFT", "detectAndCompute"), ("BRISK", "detectAndCompute"),
        ("FAST", "detectAndCompute"), ("GFTT", "detectAndCompute"), ("FAST25", "detect"),
        ("ORB_FT2", "detectAndCompute"))


def _keys(kps):
    return [(round(k.pt[0], 2), round(k.pt[1], 2)) for k in kps]


def main() -> int:
    import pixer_cv
    from pixer_cv import features
    from pixer_cv.data.sequences import load_sequence
    from pixer_cv.overdetect import find_knob
    from pixer_cv.policies import AUTO

    seq = load_sequence("sample")
    frames = [seq.image(i) for i in range(len(seq))]
    model = pixer_cv.Pixer.from_pretrained()
    print(f"Keypoints per frame on the {len(frames)} frames of the bundled sample; default "
          f"`auto` = `{AUTO}` (pixer_cv {pixer_cv.__version__}). Command: "
          "`python experiments/keypoint_counts.py`.\n")
    print("| detector (pixer_cv.create) | bare | wrap(det) | per-frame ratio min–max | "
          "not among bare | candidates | lever | `spread:0.5,pool=1` |")
    print("|---|---|---|---|---|---|---|---|")
    for name, method in ROWS:
        try:
            bare = features.create(name)
        except ValueError as exc:  # e.g. BRISK on OpenCV 5
            print(f"<!-- {name}: {exc} -->")
            continue
        wrapped = pixer_cv.wrap(features.create(name))  # the default: no network
        half = pixer_cv.wrap(features.create(name), model=model, policy="spread:0.5,pool=1")
        nb, nw, nh, ratios, new, cands = [], [], [], [], [], []
        for img in frames:
            out = [getattr(d, method)(img, None) for d in (bare, wrapped, half)]
            kb, kw, kh = (o[0] if method == "detectAndCompute" else o for o in out)
            nb.append(len(kb)), nw.append(len(kw)), nh.append(len(kh))
            ratios.append(len(kw) / max(len(kb), 1))
            base = set(_keys(kb))
            new.append(np.mean([k not in base for k in _keys(kw)]) if kw else 0.0)
            cands.append(wrapped.last_counts[0])
        target, knob = find_knob(bare) or (None, None)
        lever = "—" if knob is None else f"{type(target).__name__}.{knob.setter}"
        print(f"| {name} | {np.mean(nb):.0f} | {np.mean(nw):.0f} | {min(ratios):.3f}–{max(ratios):.3f} | "
              f"{100 * np.mean(new):.1f} % | {np.mean(cands):.0f} | `{lever}` | {np.mean(nh):.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
