"""Kept, dropped and added keypoints over PIXER's P and U maps (``cv2.drawKeypoints``).

    python examples/draw_keypoints.py [IMAGE] [--out pixer_keypoints.png]

Default image: the first frame of the bundled KITTI 00 sample. Top: P (probability), bottom:
U (uncertainty), each as a heat map behind the image (PIXER's maps: ``wrapped.featureness``).
The one-line change returns as many keypoints as bare ORB, chosen among more candidates and
spread over the image (the default ranks them by ORB's own response; ``--policy pixer`` by
PIXER's S): green = bare ORB keypoints it keeps, red = bare keypoints it replaced, yellow = the
candidates it took instead. Prints the counts.
"""
from __future__ import annotations

import argparse
from typing import Dict, Optional

import cv2
import numpy as np

from _sample import grey, sequence


def panels(image: np.ndarray, detector_factory=lambda: cv2.ORB_create(2000),
           policy: Optional[str] = None) -> Dict[str, object]:
    import pixer_cv

    bare = detector_factory().detect(image, None)                # your code, as it was
    wrapped = pixer_cv.wrap(detector_factory(), policy=policy)   # <-- the one line
    returned = wrapped.detect(image, None)
    key = lambda kp: (kp.pt, kp.octave)  # noqa: E731 - ORB may return one point at two levels
    keep_pts = {key(kp) for kp in returned}
    bare_pts = {key(kp) for kp in bare}
    dropped = [kp for kp in bare if key(kp) not in keep_pts]
    kept = [kp for kp in returned if key(kp) in bare_pts]
    added = [kp for kp in returned if key(kp) not in bare_pts]
    feat = wrapped.featureness(image)  # PIXER's maps (the default ranks by response: it loads the network only now)
    rows = []
    for name, m in (("P", feat.prob), ("U", feat.uncertainty)):
        heat = cv2.applyColorMap((255 * np.clip(m, 0, 1)).astype(np.uint8), cv2.COLORMAP_VIRIDIS)
        canvas = cv2.addWeighted(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), 0.35, heat, 0.65, 0)
        canvas = cv2.drawKeypoints(canvas, dropped, None, (0, 0, 255))
        canvas = cv2.drawKeypoints(canvas, kept, None, (0, 255, 0))
        canvas = cv2.drawKeypoints(canvas, added, None, (0, 255, 255))
        cv2.putText(canvas, f"{name}  kept {len(kept)}  replaced {len(dropped)}  added {len(added)}", (10, 28),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
        rows.append(canvas)
    return {"picture": np.vstack(rows), "kept": len(kept), "dropped": len(dropped),
            "added": len(added), "returned": len(returned), "bare": len(bare)}


def main(argv: Optional[list] = None) -> Dict[str, object]:
    ap = argparse.ArgumentParser(description="kept, replaced and added keypoints over P and U")
    ap.add_argument("image", nargs="?", default=None)
    ap.add_argument("--out", default="pixer_keypoints.png")
    ap.add_argument("--policy", default=None, help="wrap()'s policy (default: its default; pixer: PIXER's S)")
    args = ap.parse_args(argv)
    image = grey(sequence()[0][0]) if args.image is None else grey(args.image)
    res = panels(image, policy=args.policy)
    if not cv2.imwrite(args.out, res["picture"]):
        raise OSError(f"could not write {args.out}")
    print(f"ORB returned {res['bare']} keypoints; wrapped {res['returned']}: {res['kept']} kept, "
          f"{res['dropped']} replaced by {res['added']} others -> {args.out}")
    return res


if __name__ == "__main__":
    main()
