"""numpy/cv2 images → P, U, F maps at image size."""
from .backends import BACKENDS
from .pixer import NORMALIZERS, Featureness, Pixer, pixel_index
from .preprocess import to_grey_float
from .weights import read_weights, save_weights

__all__ = ["BACKENDS", "NORMALIZERS", "Featureness", "Pixer", "pixel_index", "to_grey_float",
           "read_weights", "save_weights"]
