"""``Pixer``: numpy image → the maps P and U (and a utility map, when the weights have a utility
head) at the image's size. The runtime makes maps only; a policy makes the keep-mask F
(:func:`pixer_cv.policies.apply_policy`).

Conventions (written once):
  * P (``prob``): probability that a pixel yields a robust, re-identifiable keypoint, float32 in [0, 1].
  * U (``uncertainty``): normalised Bayesian variance of P, float32 in [0, 1]; 0 = certain.
  * F (``mask``, made by a policy): uint8, 255 = keep, 0 = drop; the paper's rule is
    F = (P ≥ p_t) ∧ (U ≤ σ_t) (Eq. 1, :class:`pixer_cv.policies.Fixed`).
  * Maps are indexed [row, col] = [y, x]; pixel centres are at integer coordinates (OpenCV).
  * Coarse network outputs are placed so output cell i covers input pixels [s·i, s·i + s) and are
    upsampled bilinearly (half-pixel centres, as ``cv2.resize``) to the image size.
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

import cv2
import numpy as np

from ..model.presets import PRESETS, PresetConfig
from ..registry import Registry
from .backends import BACKENDS, ModelSource, resolve_backend
from .preprocess import pad_for_network, pixel_index, to_grey_float
from .weights import pretrained_path, read_weights

PathLike = Union[str, Path]


def _linear_at(src: np.ndarray, rows: np.ndarray, cols: np.ndarray, dst_hw: tuple[int, int]) -> np.ndarray:
    """Values of ``cv2.resize(src, dst_hw[::-1], INTER_LINEAR)`` at integer pixels (rows, cols),
    without resizing the whole map (half-pixel centres, edge-clamped, as OpenCV)."""
    sh, sw = src.shape
    if (sh, sw) == tuple(dst_hw):
        return src[rows, cols]
    fy = np.clip((rows + 0.5) * (sh / dst_hw[0]) - 0.5, 0, sh - 1)
    fx = np.clip((cols + 0.5) * (sw / dst_hw[1]) - 0.5, 0, sw - 1)
    y0, x0 = np.floor(fy).astype(np.int64), np.floor(fx).astype(np.int64)
    y1, x1 = np.minimum(y0 + 1, sh - 1), np.minimum(x0 + 1, sw - 1)
    wy, wx = (fy - y0).astype(np.float32), (fx - x0).astype(np.float32)
    top = src[y0, x0] * (1 - wx) + src[y0, x1] * wx
    bottom = src[y1, x0] * (1 - wx) + src[y1, x1] * wx
    return (top * (1 - wy) + bottom * wy).astype(np.float32)


class CoarseMaps:
    """Network-resolution P and U of one image and how they map to image pixels; the full-size
    maps are made only when asked for (most keypoint-level policies never need them).

    Args:
        prob, unc: (h, w) float32 maps at network resolution.
        net_hw: the padded network input size; hw: the image size (H, W).
        to_image: (h, w) map → (H, W) float32 map at the image size.
        exact_sampling: whether sampling the coarse maps at pixels reproduces ``to_image``.
    """

    def __init__(self, prob: np.ndarray, unc: np.ndarray, net_hw: tuple[int, int],
                 hw: tuple[int, int], to_image: Callable[[np.ndarray], np.ndarray], exact_sampling: bool,
                 utility: Optional[np.ndarray] = None) -> None:
        self.prob, self.unc, self.net_hw, self.hw = prob, unc, tuple(net_hw), tuple(hw)
        self.utility = utility  # (h, w) float32 keypoint utility, or None (no utility head)
        self._to_image = to_image
        self.exact_sampling = exact_sampling  # True when sampling reproduces the full maps

    def utility_at(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """The utility map at integer pixels (rows, cols) of the image (bilinear, as ``at``)."""
        if self.utility is None:
            raise ValueError("this model has no utility head (weights without one)")
        if self.exact_sampling:
            return _linear_at(self.utility, rows, cols, self.net_hw)
        return self._to_image(self.utility)[rows, cols]

    def full(self) -> tuple[np.ndarray, np.ndarray]:
        return self._to_image(self.prob), self._to_image(self.unc)

    def at(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (_linear_at(self.prob, rows, cols, self.net_hw), _linear_at(self.unc, rows, cols, self.net_hw))


class Featureness:
    """Featureness maps of one image (all H×W, the input image's size).

    Attributes:
        prob: float32 P in [0, 1] (after the optional per-image normalisation).
        uncertainty: float32 U in [0, 1], 0 = certain.
        mask: uint8 F, 255 keep / 0 drop — set by a policy
            (:func:`pixer_cv.policies.apply_policy`); the runtime makes maps only, so a
            Featureness straight from :meth:`Pixer.featureness` keeps every pixel.
        policy: the :class:`pixer_cv.policies.Policy` that made ``mask`` (None: none applied).

    ``prob`` and ``uncertainty`` may be computed on first access (from the network's coarse
    output); :meth:`at` then samples the coarse maps directly, with the same values (≤ 1e-5).
    """

    __slots__ = ("_prob", "_unc", "_mask", "policy", "_coarse", "_hw")

    def __init__(self, prob: Optional[np.ndarray], uncertainty: Optional[np.ndarray],
                 mask: Optional[np.ndarray] = None, policy: Any = None, *,
                 coarse: Optional[CoarseMaps] = None) -> None:
        if (prob is None or uncertainty is None) and coarse is None:
            raise ValueError("Featureness needs prob and uncertainty maps")
        self._prob, self._unc, self._mask = prob, uncertainty, mask
        self.policy, self._coarse = policy, coarse
        self._hw = tuple(prob.shape[:2]) if prob is not None else tuple(coarse.hw)  # type: ignore[union-attr]

    def with_mask(self, mask: Optional[np.ndarray], policy: Any) -> "Featureness":
        """The same maps with the keep-mask F a policy made (uint8 H×W, 255 keep; None = keep
        every pixel, made only if :attr:`mask` is read)."""
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != self._hw or mask.dtype != np.uint8:
                raise ValueError(f"mask must be uint8 {self._hw}, got {mask.dtype} {mask.shape}")
        return Featureness(self._prob, self._unc, mask, policy, coarse=self._coarse)

    @property
    def keeps_all(self) -> bool:
        """Whether F keeps every pixel (no mask made, or one without a zero)."""
        return self._mask is None or cv2.countNonZero(self._mask) == self._mask.size

    @property
    def mask(self) -> np.ndarray:
        if self._mask is None:
            self._mask = np.full(self._hw, 255, np.uint8)
        return self._mask

    def _materialise(self) -> None:
        if self._prob is None or self._unc is None:
            self._prob, self._unc = self._coarse.full()  # type: ignore[union-attr]

    @property
    def prob(self) -> np.ndarray:
        self._materialise()
        return self._prob  # type: ignore[return-value]

    @property
    def uncertainty(self) -> np.ndarray:
        self._materialise()
        return self._unc  # type: ignore[return-value]

    @property
    def keep_fraction(self) -> float:
        """Fraction of the image area where F keeps keypoints."""
        if self._mask is None:
            return 1.0
        return float(np.count_nonzero(self._mask)) / max(self._mask.size, 1)

    def at(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(P, U, keep) sampled at (N, 2) float (x, y) points (nearest pixel, clipped to the image)."""
        rows, cols = pixel_index(points, self._hw)
        keep = self._mask[rows, cols] > 0 if self._mask is not None else np.ones(len(rows), bool)
        if self._prob is None and self._coarse is not None and self._coarse.exact_sampling:
            prob, unc = self._coarse.at(rows, cols)
            return prob, unc, keep
        return self.prob[rows, cols], self.uncertainty[rows, cols], keep

    @property
    def has_utility(self) -> bool:
        """Whether the model that made these maps has a utility head."""
        return self._coarse is not None and self._coarse.utility is not None

    def utility_at(self, points: np.ndarray) -> np.ndarray:
        """(N,) float32 keypoint utility (probability that a keypoint there makes a correct
        match, issue #27) at (N, 2) (x, y) points (their pixels, as :meth:`at`)."""
        if not self.has_utility:
            raise ValueError("no utility map: the model has no utility head (weights without one)")
        rows, cols = pixel_index(points, self._hw)
        return self._coarse.utility_at(rows, cols).astype(np.float32)  # type: ignore[union-attr]

    def __repr__(self) -> str:
        return (f"Featureness({self._hw[1]}x{self._hw[0]}, policy={self.policy!r}, "
                f"keep_fraction={self.keep_fraction:.3f})")


# Per-image normalisations of P (the paper notes SiLK's P range varies per image).
NORMALIZERS: Registry[Callable[[np.ndarray], np.ndarray]] = Registry("normalisation")
NORMALIZERS.register("none", lambda p: p)


@NORMALIZERS.register("minmax")
def _minmax(p: np.ndarray) -> np.ndarray:
    lo, hi = float(p.min()), float(p.max())
    if hi - lo < 1e-12:
        return np.zeros_like(p)
    return ((p - lo) / (hi - lo)).astype(np.float32)


class Pixer:
    """PIXER featureness estimator.

    Args:
        preset: network preset name ("lite" CPU default, "silk-vgg4" paper-faithful).
        weights: path to a pixer_cv weight file, a state dict, or None for random init
            (useful for tests and training only: random weights give meaningless maps).
        device: torch device string.
        backend: inference backend name (see ``pixer_cv.runtime.BACKENDS``); ``"auto"``
            = onnxruntime when installed, else torch (:meth:`from_pretrained`'s ``auto``
            prefers the shipped int8 graph).
        inference_scale: run the network on the image resized by this factor (0 < s ≤ 1)
            and upsample P/U back: faster, coarser.
        source / meta: a prepared :class:`ModelSource` (ONNX graph bytes; what
            :meth:`from_pretrained` and :meth:`from_onnx` build) and its provenance, instead
            of ``weights``.

    Building from ``weights`` needs PyTorch. Torch-free inference: :meth:`from_onnx`, or
    :meth:`from_pretrained` with an ONNX backend (the shipped ``.onnx`` graph is used).
    Threads: :func:`pixer_cv.runtime.threads.set_threads` (or ``torch.set_num_threads``).
    """

    def __init__(self, preset: str = "lite", weights: Union[PathLike, Mapping[str, Any], None] = None,
                 *, device: str = "cpu", backend: str = "auto", inference_scale: float = 1.0,
                 source: Optional[ModelSource] = None, meta: Optional[Dict[str, Any]] = None) -> None:
        config = PRESETS.get(preset)
        if source is not None:  # a prepared model (the ONNX constructors): no torch needed
            if weights is not None:
                raise ValueError("give weights or a prepared source, not both")
            self._setup(config, source, backend=backend, device=device,
                        inference_scale=inference_scale, meta=dict(meta or {}), is_random=False)
            return
        meta = dict(meta or {})
        from .backends import require_torch

        require_torch()  # a clear error on a torch-free install
        from ..model.network import PixerNet

        net = PixerNet(config)
        if weights is not None:
            if isinstance(weights, (str, Path)):
                payload = read_weights(weights)
                if payload["preset"].upper() != preset.upper():
                    raise ValueError(
                        f"{weights} holds weights for preset {payload['preset']!r}, not {preset!r}"
                    )
                state, source = payload["state_dict"], str(weights)
                meta = dict(payload.get("meta", {}))
            else:
                state, source = dict(weights), "the given state dict"
            if any(k.startswith("utility_head.") for k in state):
                arch = dict((meta.get("utility_head") or {}).get("arch", {}))
                table = state.get("utility_head.position.table")
                if table is not None:  # a state dict alone still says the table's size
                    arch.setdefault("grid_rows", int(table.shape[0]))
                    arch.setdefault("grid_cols", int(table.shape[1]))
                net.add_utility_head(**arch)
            try:
                net.load_state_dict(state, strict=True)
            except RuntimeError as exc:
                raise ValueError(
                    f"{source} does not match the {preset!r} architecture: "
                    f"{str(exc).splitlines()[0]}"
                ) from None
        self._setup(config, ModelSource(net=net.eval()), backend=backend, device=device,
                    inference_scale=inference_scale, meta=meta, is_random=weights is None)

    def _setup(self, config: PresetConfig, source: ModelSource, *, backend: str, device: str,
               inference_scale: float, meta: Dict[str, Any], is_random: bool) -> None:
        if isinstance(inference_scale, bool) or not 0.0 < float(inference_scale) <= 1.0:
            raise ValueError(f"inference_scale must be in (0, 1], got {inference_scale}")
        self.config = config
        self.inference_scale = float(inference_scale)
        self.meta = meta
        self.is_random = is_random
        self._source = source
        self.backend_name = resolve_backend(backend)
        self._run = BACKENDS.get(self.backend_name)(source, device=device)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_pretrained(cls, name: str = "default", *, backend: str = "auto", **kwargs: Any) -> "Pixer":
        """Shipped weights by name (sha256-checked); raises if none are shipped.

        With an ONNX backend (``onnxruntime``/``onnxruntime-int8``/``cv2.dnn``, or ``auto``
        with onnxruntime installed) the shipped ONNX graph runs and torch is not imported;
        :attr:`net` then loads the ``.pt`` weights on first access. ``auto`` picks the shipped
        int8 graph (``onnxruntime-int8``; its error against float32 is in docs/performance.md) when the
        entry has one; ``backend="onnxruntime"`` runs the float32 graph.
        """
        path, info = pretrained_path(name)
        resolved = resolve_backend(backend)
        if backend == "auto" and resolved == "onnxruntime" and info.get("int8"):
            resolved = "onnxruntime-int8"
        if resolved in ONNX_BACKENDS and info.get("onnx"):
            onnx_path, _ = pretrained_path(name, kind="onnx")
            int8 = None
            if resolved == "onnxruntime-int8":
                int8 = pretrained_path(name, kind="int8")[0].read_bytes()
            preset = info["preset"]
            source = ModelSource(onnx=onnx_path.read_bytes(), int8=int8,
                                 net_factory=lambda: cls(preset, weights=path, backend="torch").net)
            return cls(preset, source=source, backend=resolved, meta=dict(info.get("meta", {})),
                       **kwargs)
        return cls(preset=info["preset"], weights=path, backend=resolved, **kwargs)

    @classmethod
    def from_onnx(cls, path: Union[PathLike, bytes], preset: str = "lite", *, backend: str = "auto",
                  inference_scale: float = 1.0) -> "Pixer":
        """Torch-free: an ONNX graph written by ``pixer-cv export --onnx`` (or its bytes).

        Args:
            path: ``.onnx`` file (or its bytes) with dynamic (B, H, W).
            preset: the preset it was exported from (gives stride and padding); checked
                against the graph's ``pixer_cv.preset`` metadata when onnxruntime can read it.
            backend: ``"onnxruntime"``, ``"cv2.dnn"`` or ``"auto"`` (onnxruntime if
                installed, else cv2.dnn). An int8 graph (``pixer-cv export --int8``) runs as
                ``onnxruntime-int8``.
        """
        if backend == "auto":
            backend = resolve_backend("auto")
            backend = backend if backend in ONNX_BACKENDS else "cv2.dnn"
        if backend not in ONNX_BACKENDS:
            raise ValueError(f"from_onnx needs an ONNX backend {sorted(ONNX_BACKENDS)}, got {backend!r}")
        if isinstance(path, (bytes, bytearray)):
            data, where = bytes(path), "the given ONNX bytes"
        else:
            p = Path(path)
            if not p.is_file():
                raise FileNotFoundError(f"ONNX file not found: {p}")
            data, where = p.read_bytes(), str(p)
        from .quantize import is_quantized

        quantized = is_quantized(data)
        if quantized and backend == "onnxruntime":
            backend = "onnxruntime-int8"
        try:
            self = cls(preset, source=ModelSource(onnx=data, int8=data if quantized else None),
                       backend=backend, device="cpu", inference_scale=inference_scale,
                       meta={"onnx": where})
        except (ImportError, ValueError):
            raise
        except Exception as exc:  # corrupt / foreign graph: the runtime's own error types
            raise ValueError(f"could not load {where} as a PIXER ONNX graph: "
                             f"{exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
                             ) from None
        _check_onnx_preset(self._run, preset, where)
        return self

    @classmethod
    def load(cls, path: Optional[PathLike] = None, **kwargs: Any) -> "Pixer":
        """The one model loader: the shipped weights (``path=None``, :meth:`from_pretrained`), a
        weight file written by ``pixer-cv train`` / :func:`save_weights` (preset read from it),
        or an ``.onnx`` file (:meth:`from_onnx`). ``kwargs``: ``backend=``, … as those take.

        Raises:
            FileNotFoundError: ``path`` does not exist.
        """
        if path is None:
            return cls.from_pretrained(**kwargs)
        if not Path(path).is_file():
            raise FileNotFoundError(f"weight file not found: {path}")
        if str(path).lower().endswith(".onnx"):
            return cls.from_onnx(path, **kwargs)
        payload = read_weights(path)
        return cls(preset=payload["preset"], weights=path, **kwargs)

    @property
    def net(self) -> Any:
        """The torch ``PixerNet`` (needs torch; loaded on first access for ONNX-built models)."""
        return self._source.network()

    @property
    def has_utility(self) -> bool:
        """Whether this model has a utility head (issue #27; ``pixer-cv calibrate`` writes
        one): its maps then include a utility map, and the ``auto`` policy vetoes by it."""
        src = self._source
        if src._net is not None:
            return getattr(src._net, "utility_head", None) is not None
        if "utility_head" in self.meta:
            return True
        graph = src._int8 if src._int8 is not None else src._onnx
        return graph is not None and b"utility_head" in graph

    # ------------------------------------------------------------------ inference
    def pad_to_network(self, grey: np.ndarray) -> np.ndarray:
        """(H, W) float32 grey image → replicate-padded to this network's input multiple."""
        return pad_for_network(grey, self.config)

    def to_image_size(self, out: np.ndarray, net_hw: tuple[int, int], hw: tuple[int, int]) -> np.ndarray:
        """A network output map of a padded (``net_hw``) input → (H, W) = ``hw`` float32 at the
        original image size (valid-border re-pad, stride upsampling, crop)."""
        b = self.config.border
        if b:  # valid padding: re-pad with the edge values
            out = cv2.copyMakeBorder(out, b, b, b, b, cv2.BORDER_REPLICATE)
        if out.shape != tuple(net_hw):
            out = cv2.resize(out, (net_hw[1], net_hw[0]), interpolation=cv2.INTER_LINEAR)
        h, w = hw
        if self.inference_scale != 1.0:
            return cv2.resize(out[: self._scaled(h), : self._scaled(w)], (w, h),
                              interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(out[:h, :w])

    def _scaled(self, n: int) -> int:
        return max(1, int(round(n * self.inference_scale)))

    def _prepare(self, image: np.ndarray, name: str) -> np.ndarray:
        grey = to_grey_float(image, name)
        if self.inference_scale != 1.0:
            h, w = grey.shape
            grey = cv2.resize(grey, (self._scaled(w), self._scaled(h)), interpolation=cv2.INTER_AREA)
        return self.pad_to_network(grey)

    def maps(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw (P, U), each float32 H×W in [0, 1], at the image's size."""
        return self.maps_batch([image])[0]

    def maps_batch(self, images: Sequence[np.ndarray]) -> List[tuple[np.ndarray, np.ndarray]]:
        """:meth:`maps` for a list; same-size images run as one batch."""
        return [c.full() for c in self.coarse_maps_batch(images)]

    def coarse_maps_batch(self, images: Sequence[np.ndarray]) -> List[CoarseMaps]:
        """Network-resolution (P, U) of each image with their mapping to image pixels: the one
        source of every map this class returns. Override it to supply maps from elsewhere
        (precomputed maps, test doubles with known maps)."""
        if not isinstance(images, (list, tuple)):
            raise TypeError("images must be a list or tuple of numpy arrays")
        prepared = [self._prepare(img, f"images[{i}]") for i, img in enumerate(images)]
        results: List[Optional[CoarseMaps]] = [None] * len(images)
        groups: Dict[tuple[int, int], List[int]] = {}
        for i, p in enumerate(prepared):
            groups.setdefault(p.shape, []).append(i)
        exact = self.inference_scale == 1.0 and self.config.border == 0
        for shape, idx in groups.items():
            if len(idx) == 1:  # a view, no copy
                batch = prepared[idx[0]][None, None]
            else:
                batch = np.stack([prepared[i] for i in idx])[:, None]
            maps = self._run(batch)
            probs, uncs = maps[0], maps[1]
            utils = maps[2] if len(maps) > 2 else None
            for j, i in enumerate(idx):
                hw = images[i].shape[:2]
                results[i] = CoarseMaps(probs[j], uncs[j], shape, hw,
                                         functools.partial(self.to_image_size, net_hw=shape, hw=hw), exact,
                                         None if utils is None else utils[j])
        return results  # type: ignore[return-value]

    def featureness(self, image: np.ndarray, *, normalize: str = "none") -> Featureness:
        """P and U for one image (see the module docstring). Maps only: no policy is applied
        (F keeps every pixel) — :func:`pixer_cv.policies.apply_policy` makes F, and
        :func:`pixer_cv.wrap` applies its policy itself.

        Args:
            image: H×W[×C] uint8/uint16/float image (see ``pixer_cv.runtime.preprocess``).
            normalize: per-image normalisation of P (:data:`NORMALIZERS`: "none" or "minmax").
        """
        return self.featureness_batch([image], normalize=normalize)[0]

    def featureness_batch(self, images: Sequence[np.ndarray], *,
                          normalize: str = "none") -> List[Featureness]:
        """:meth:`featureness` for a list of images. Without normalisation the full-size maps
        are made on first access (a keypoint rule samples the coarse maps directly)."""
        norm = NORMALIZERS.get(normalize)
        out = []
        for coarse in self.coarse_maps_batch(images):
            if normalize != "none":
                prob, unc = coarse.full()
                out.append(Featureness(norm(prob), unc))
            else:
                out.append(Featureness(None, None, coarse=coarse))
        return out

    def __repr__(self) -> str:
        state = "random weights" if self.is_random else "trained weights"
        return f"Pixer(preset={self.config.name!r}, backend={self.backend_name!r}, {state})"


ONNX_BACKENDS = frozenset({"onnxruntime", "onnxruntime-int8", "cv2.dnn"})


def _check_onnx_preset(run: Any, preset: str, where: str) -> None:
    session = getattr(run, "session", None)
    if session is None:
        return
    names = {i.name for i in session.get_inputs()} | {o.name for o in session.get_outputs()}
    if not {"image", "prob", "uncertainty"} <= names:
        raise ValueError(f"{where} is not a PIXER graph (needs input 'image' and outputs 'prob', "
                         f"'uncertainty'; has {sorted(names)})")
    stored = session.get_modelmeta().custom_metadata_map.get("pixer_cv.preset")
    if stored is not None and stored.upper() != preset.upper():
        raise ValueError(f"{where} was exported from preset {stored!r}, not {preset!r}")
