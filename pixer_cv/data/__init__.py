"""Data: image folders, photometric augmentation, homography pairs, VO sequences."""
