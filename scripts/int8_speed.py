"""int8 vs float featureness speed on this CPU, against ORB-2000 detectAndCompute (issue #33): min / median of 30 calls after 5 warm-ups.

    python scripts/int8_speed.py
"""
import time, numpy as np, cv2
from pixer_cv.runtime import Pixer
from pixer_cv.runtime.cpu import isa_summary
from pixer_cv.data.sequences import sample_path
img = cv2.imread(str(sorted((sample_path() / "images").iterdir())[0]), cv2.IMREAD_GRAYSCALE)
def t(fn, n=30):
    for _ in range(5): fn()
    ts = []
    for _ in range(n):
        t0 = time.perf_counter(); fn(); ts.append(time.perf_counter() - t0)
    return 1e3 * min(ts), 1e3 * float(np.median(ts))
orb = cv2.ORB_create(2000)
print(isa_summary())
o = t(lambda: orb.detectAndCompute(img, None))
i8 = Pixer.from_pretrained(); f32 = Pixer.from_pretrained(backend="onnxruntime")
a = t(lambda: i8.featureness(img)); b = t(lambda: f32.featureness(img))
print(f"ORB-2000 detectAndCompute {o[0]:.1f} / {o[1]:.1f} ms")
print(f"featureness int8 {a[0]:.1f} / {a[1]:.1f} ms ({a[0]/o[0]:.2f} / {a[1]/o[1]:.2f} x ORB)")
print(f"featureness float onnx {b[0]:.1f} / {b[1]:.1f} ms ({b[0]/o[0]:.2f} / {b[1]/o[1]:.2f} x ORB)")
print(f"int8 / float: {a[0]/b[0]:.2f} (min) / {a[1]/b[1]:.2f} (median)")
