"""Learned detectors behind the Feature2D-like interface (installed as ``pixer_cv.adapters``)."""
