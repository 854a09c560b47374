"""Reading photographs and height maps safely; writing heights and pictures (atomically, through
:mod:`basrelief.core.files`).

Everything that touches the file system for images lives here, so that the stages stay pure
functions of arrays. Every refusal is an :class:`~basrelief.core.errors.InputError` naming the file.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import sys
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

MAX_PIXELS = 40_000_000  # larger photos are refused before they are decoded
from .errors import InputError
from .files import as_path, atomic_path, write_json
from .geometry import LUMA



# --------------------------------------------------------------------------------------------- reading

@contextlib.contextmanager
def native_stderr_silenced() -> Iterator[None]:
    """File descriptor 2 to /dev/null for a moment: native code (libtiff inside Pillow, the LiteRT runtime)
    prints straight to it, past Python's sys.stderr, and the command line promises one line of error."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, AttributeError, ValueError):  # no usable stderr (a daemon): nothing to silence
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


@contextlib.contextmanager
def _quiet_decoders() -> Iterator[None]:
    """Silence the decoders' own warnings, log records and C-level messages about damaged files.

    On the command line any of them would print extra lines beside the one we promise; the file
    is then read anyway, or refused with an :class:`InputError` that says what is wrong.
    """
    logs = [logging.getLogger(name) for name in ("tifffile", "PIL")]
    levels = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.CRITICAL + 1)
    try:
        with warnings.catch_warnings(), native_stderr_silenced():
            warnings.simplefilter("ignore")
            yield
    finally:
        for log, level in zip(logs, levels):
            log.setLevel(level)


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not an image file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the file is empty")


def _is_tiff(path: Path) -> bool:
    return path.suffix.lower() in (".tif", ".tiff")


def _read_tiff(path: Path, max_pixels: int) -> np.ndarray:
    """A TIFF's first image through tifffile, which reads what Pillow cannot (float64, float16,
    float RGB): (H, W) or (H, W, samples), its size checked before the pixels are decoded."""
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            # The first page only: a damaged file can chain (or loop) its pages for ever, and
            # tifffile's series would walk them all before giving the first.
            page = tif.pages.first
            shape, axes = tuple(page.shape), page.axes
            planes = [n for n, ax in zip(shape, axes) if ax in "YX"]
            if len(planes) != 2 or min(planes) < 1:
                raise InputError(f"{path}: the TIFF holds no 2-D image (axes {axes}, shape {shape})")
            w, h = planes[1], planes[0]
            if w * h > max_pixels or int(np.prod(shape)) > 4 * max_pixels:
                raise InputError(f"{path}: {w}x{h} is {w * h / 1e6:.1f} megapixels, over the limit of {max_pixels / 1e6:.1f}")
            a = page.asarray()
    except InputError:
        raise
    except Exception as exc:  # tifffile raises many types for damaged files
        raise InputError(f"{path}: cannot read the TIFF ({type(exc).__name__}: {exc})") from None
    if a.size == 0:
        raise InputError(f"{path}: the TIFF's image has no pixels (shape {a.shape})")
    if np.iscomplexobj(a):
        raise InputError(f"{path}: the TIFF holds complex numbers, not heights or grey levels")
    if "S" in axes:  # samples (colour channels) last
        a = np.moveaxis(a, axes.index("S"), -1)
        axes = axes.replace("S", "") + "S"
    while a.ndim > (3 if axes.endswith("S") else 2):  # pages, planes, time: the first one
        a, axes = a[0], axes[1:]
    return a


def _open_checked(path: Path, max_pixels: int) -> Image.Image:
    """Open ``path`` with Pillow, checking existence, emptiness and the pixel count before decoding."""
    _check_file(path)
    try:
        with warnings.catch_warnings():
            # Pillow's own bomb check warns or raises at its limit; ours below is the one that decides.
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(path)
    except Image.DecompressionBombError as exc:
        claimed = re.search(r"\((\d+) pixels\)", str(exc))
        size = f"{int(claimed.group(1)) / 1e6:,.0f} megapixels" if claimed else "an absurd size"
        raise InputError(f"{path}: the image claims {size}, over the limit of {max_pixels / 1e6:.1f} "
                         "(a decompression bomb?)") from None
    except UnidentifiedImageError:
        raise InputError(f"{path}: not an image file basrelief can read (JPEG, PNG, TIFF, WebP, BMP, PGM/PPM, GIF)") from None
    except MemoryError:
        raise
    except Exception as exc:  # Pillow's parsers raise OSError, ValueError, SyntaxError, struct.error...
        raise InputError(f"{path}: cannot read the image ({type(exc).__name__}: {exc})") from None
    w, h = img.size
    if w * h > max_pixels or w < 1 or h < 1:
        img.close()
    if w * h > max_pixels:
        raise InputError(f"{path}: {w}x{h} is {w * h / 1e6:.1f} megapixels, over the limit of {max_pixels / 1e6:.1f}")
    if w < 1 or h < 1:
        raise InputError(f"{path}: the image has no pixels")
    return img


def _decode(img: Image.Image, path: Path) -> Image.Image:
    """Force decoding (so truncation is found here) and apply the EXIF orientation.

    Returns an image in memory and closes ``img``'s file, which would otherwise stay open until the
    garbage collector finds it (a server reading many photos runs out of file handles first)."""
    try:
        img.load()
        out = ImageOps.exif_transpose(img)
        return out.copy() if out is img else out
    except MemoryError:
        raise
    except Exception as exc:  # as above: any decoder's failure is the file's
        raise InputError(f"{path}: the image data is damaged or truncated ({exc})") from None
    finally:
        img.close()


def _to_float(img: Image.Image) -> tuple[np.ndarray, np.ndarray | None]:
    """Any Pillow mode to float32 channels in [0, 1] (H, W) or (H, W, 3), plus alpha if any."""
    mode = img.mode
    alpha = None
    if mode in ("I;16", "I;16B", "I;16L", "I;16N"):
        a = np.asarray(img, dtype=np.float32) / 65535.0
    elif mode == "I":
        a = np.asarray(img, dtype=np.float64)
        top = 65535.0 if a.max(initial=0) <= 65535 else float(2**31 - 1)
        a = (a / top).astype(np.float32)
    elif mode == "F":
        a = np.asarray(img, dtype=np.float32)
    elif mode in ("1", "L"):
        a = np.asarray(img.convert("L"), dtype=np.float32) / 255.0
    elif mode == "LA":
        la = np.asarray(img, dtype=np.float32) / 255.0
        a, alpha = la[..., 0], la[..., 1]
    else:
        has_alpha = mode in ("RGBA", "PA", "La") or (mode == "P" and "transparency" in img.info)
        rgb = img.convert("RGBA" if has_alpha else "RGB")
        arr = np.asarray(rgb, dtype=np.float32) / 255.0
        a = arr[..., :3]
        if has_alpha:
            alpha = arr[..., 3]
    return a, alpha


def _over_white(a: np.ndarray, alpha: np.ndarray | None) -> np.ndarray:
    """Composite on white: a cut-out face on a transparent background reads as a face on paper."""
    if alpha is None:
        return a
    al = alpha[..., None] if a.ndim == 3 else alpha
    return a * al + (1.0 - al)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1's encoding (float32), as a camera writes linear light into a photo's file."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1's decoding (float64): the linear light a photo's sRGB-encoded values stand for."""
    x = np.clip(np.asarray(encoded, np.float64), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def read_image(path: str | os.PathLike, *, colour: bool = False, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """Read a picture as float32 in [0, 1]: grey (H, W) by default, or RGB (H, W, 3) with ``colour``.

    JPEG, PNG (8/16-bit, palette, alpha), TIFF (8/16-bit and float), PGM/PPM, WebP, BMP and the first
    frame of a GIF. The EXIF orientation is applied; alpha is composited over white.
    """
    with _quiet_decoders():
        return _read_image(as_path(path, InputError), colour, max_pixels)


def _read_image(path: Path, colour: bool, max_pixels: int) -> np.ndarray:
    path = Path(path)
    try:
        img = _decode(_open_checked(path, max_pixels), path)
    except InputError:
        if not _is_tiff(path) or not path.is_file() or path.stat().st_size == 0:
            raise
        a, floating = _tiff_as_picture(path, max_pixels), True
    else:
        a, alpha = _to_float(img)
        a, floating = _over_white(a, alpha), img.mode == "F"
    return _finish(path, a, floating, colour)


def _finish(path: Path, a: np.ndarray, floating: bool, colour: bool) -> np.ndarray:
    """Decoded samples as :func:`read_image` gives them: finite, a float image's range mapped into [0, 1], grey
    or RGB as asked, float32."""
    if not np.all(np.isfinite(a)):
        raise InputError(f"{path}: the image holds NaN or infinite values")
    if floating:  # float images carry their own range; map it into [0, 1]
        lo, hi = float(a.min()), float(a.max())
        top = max(abs(lo), abs(hi))  # divide first: near the float64 limit, hi - lo itself overflows
        a = ((a / top - lo / top) / (hi / top - lo / top)).astype(np.float32) if hi > lo else np.zeros(a.shape, np.float32)
    if colour and a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=-1)
    elif not colour and a.ndim == 3:
        a = a @ LUMA
    return np.ascontiguousarray(np.clip(a, 0.0, 1.0), dtype=np.float32)


# libjpeg's DCT scaling: a JPEG decodes at 1/2, 1/4 or 1/8 of its size for a fraction of a full decode's time and
# memory (each output pixel is the mean of the r x r block it covers, taken from the DCT coefficients).
JPEG_REDUCTIONS = (8, 4, 2, 1)
_DCT_FORMATS = ("JPEG", "MPO")  # MPO: a camera's JPEG with its previews after it, decoded as a JPEG
_SWAPS_AXES = (5, 6, 7, 8)  # EXIF orientations that turn the picture a quarter turn (its width becomes its height)
# Modes whose samples cannot be averaged as they are (palette indices, bits, a 16-bit mode Pillow cannot reduce).
_AVERAGEABLE = {"1": "L", "P": "RGB", "PA": "RGBA", "I;16": "I", "I;16B": "I", "I;16L": "I", "I;16N": "I"}


def _reducible(img: Image.Image) -> Image.Image:
    if img.mode == "P" and "transparency" in img.info:
        return img.convert("RGBA")
    return img.convert(_AVERAGEABLE[img.mode]) if img.mode in _AVERAGEABLE else img


class Photo:
    """A photograph opened and checked (it exists, it is an image, its pixel count is within the limit) but not
    decoded: :meth:`picture` decodes it at a whole-number reduction, a JPEG by DCT scaling (only the reduced
    picture is ever in memory), any other format whole once and then averaged over r x r blocks.

    ``size`` is its (width, height) as shown, EXIF orientation applied. Reduced picture pixel ``(i, j)`` covers
    the photo's pixels ``[r*i, r*i + r)`` (before the orientation is applied): its centre is at photo pixel
    ``r*i + (r - 1) / 2``, within one reduced pixel also after a flip of a side that ``r`` does not divide.
    """

    def __init__(self, path: str | os.PathLike, max_pixels: int = MAX_PIXELS):
        self.path = as_path(path, InputError)
        self.max_pixels = max_pixels
        self._whole: Image.Image | None = None  # a non-JPEG, decoded once
        self._float_tiff = False  # a TIFF only tifffile reads: read whole by read_image, never reduced
        with _quiet_decoders():
            try:
                img = _open_checked(self.path, max_pixels)
            except InputError:
                if not _is_tiff(self.path) or not self.path.is_file() or self.path.stat().st_size == 0:
                    raise
                self._float_tiff, self.format, raw, orientation = True, "TIFF", None, 1
            else:
                with img:
                    self.format, raw = img.format, img.size
                    try:
                        orientation = img.getexif().get(0x0112, 1)
                    except Exception:  # noqa: BLE001 - damaged EXIF: _decode says what it makes of it
                        orientation = 1
        self._raw = raw  # (width, height) as stored, before the orientation
        if raw is None:
            self.size = None
        else:
            self.size = (raw[1], raw[0]) if orientation in _SWAPS_AXES else raw

    @property
    def reductions(self) -> tuple[int, ...]:
        """The reductions this photo decodes at cheaply, largest first (1 only: decoded whole, then averaged)."""
        return JPEG_REDUCTIONS if self.format in _DCT_FORMATS else (1,)

    def reduction_for(self, at_least: tuple[int, int]) -> int:
        """The largest reduction that keeps the picture at least ``at_least`` (width, height) pixels; any whole
        number for a photo decoded whole, one of :data:`JPEG_REDUCTIONS` for a JPEG."""
        if self.size is None:
            return 1
        fit = max(1, min(self.size[0] // max(1, at_least[0]), self.size[1] // max(1, at_least[1])))
        if self.format in _DCT_FORMATS:
            return next(r for r in JPEG_REDUCTIONS if r <= fit)
        return fit

    def picture(self, reduction: int = 1, *, colour: bool = True) -> tuple[np.ndarray, int]:
        """The photo as :func:`read_image` gives it, reduced ``reduction`` times along each side (a JPEG: to the
        nearest of its DCT scalings not smaller than asked); and the reduction it was decoded at."""
        with _quiet_decoders():
            if self._float_tiff:
                return _read_image(self.path, colour, self.max_pixels), 1
            img, got = self._decoded(max(1, int(reduction)))
            a, alpha = _to_float(img)
            a, floating = _over_white(a, alpha), img.mode == "F"
            del img
        return _finish(self.path, a, floating, colour), got

    def _decoded(self, r: int) -> tuple[Image.Image, int]:
        if self.format in _DCT_FORMATS:
            img = _open_checked(self.path, self.max_pixels)
            if r > 1:
                # draft() takes the smallest DCT scaling whose picture is at least this big: W // r keeps r itself.
                img.draft(None, (max(1, self._raw[0] // r), max(1, self._raw[1] // r)))
            got = max(1, round(self._raw[0] / img.size[0]))
            return _decode(img, self.path), got
        if self._whole is None:
            self._whole = _decode(_open_checked(self.path, self.max_pixels), self.path)
        if r == 1:
            return self._whole, 1
        return _reducible(self._whole).reduce(r), r

    def close(self) -> None:
        """Let go of a whole decoded picture (a non-JPEG's) before the photo itself is let go of."""
        self._whole = None

    def __enter__(self) -> "Photo":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _tiff_as_picture(path: Path, max_pixels: int) -> np.ndarray:
    """A TIFF Pillow cannot open (float64, float16, float RGB) as float64 grey or RGB, range unmapped."""
    a = _read_tiff(path, max_pixels).astype(np.float64)
    if a.ndim == 3:
        a = a[..., :3] if a.shape[-1] >= 3 else a[..., 0]
    return a


def _sidecar_scale(side: Path) -> tuple[float, float]:
    """The min and max a 16-bit PNG's levels span, from its ``.json`` sidecar."""
    try:
        scale = json.loads(side.read_text())
        lo, hi = float(scale["min"]), float(scale["max"])
    except (OSError, ValueError, TypeError, KeyError, IndexError) as exc:
        raise InputError(f"{side}: not a height scale sidecar (a JSON object with numbers \"min\" and \"max\"): "
                         f"{type(exc).__name__}: {exc}") from None
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InputError(f"{side}: the height scale's min and max must be finite numbers, got {lo} and {hi}")
    return lo, hi


def mm_per_pixel(path: str | os.PathLike) -> float | None:
    """The grid spacing a height map in millimetres declares in its ``.json`` sidecar (what ``basrelief
    mesh -o MAP.png|.tif`` and ``relief_mm.png`` carry), or None for a map in pixel units."""
    side = Path(path).with_suffix(".json")
    try:
        scale = json.loads(side.read_text())
        step = float(scale["mm_per_pixel"]) if scale.get("units") == "mm" else None
    except (OSError, ValueError, TypeError, KeyError, AttributeError):
        return None
    return step if step is not None and np.isfinite(step) and step > 0 else None


def read_height(path: str | os.PathLike, *, max_pixels: int = MAX_PIXELS) -> np.ndarray:
    """Read a height or depth map as float32, in its own units.

    A float TIFF is read as stored. A 16-bit PNG is mapped back through the scale in its sidecar
    ``<name>.json`` (written by :func:`write_height_png16`) when there is one, else to [0, 1].
    Colour images are reduced to grey. NaN or infinite heights are refused.
    """
    with _quiet_decoders():
        return _read_height(as_path(path, InputError), max_pixels)


def _read_height(path: Path, max_pixels: int) -> np.ndarray:
    path = Path(path)
    if _is_tiff(path):
        _check_file(path)
        with np.errstate(over="ignore", invalid="ignore"):  # out-of-range values become inf, refused below
            a = _read_tiff(path, max_pixels).astype(np.float32)
        if a.ndim == 3:
            a = a[..., :3] @ LUMA if a.shape[-1] >= 3 else a[..., 0]
    else:
        a, _ = _to_float(_decode(_open_checked(path, max_pixels), path))
        if a.ndim == 3:
            a = a @ LUMA
        side = path.with_suffix(".json")
        if side.exists():
            lo, hi = _sidecar_scale(side)
            with np.errstate(over="ignore", invalid="ignore"):
                a = (lo + a.astype(np.float64) * (hi - lo)).astype(np.float32)
    if a.ndim != 2:
        raise InputError(f"{path}: a height map must be a single-channel image, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{path}: the height map holds NaN or infinite values")
    return np.ascontiguousarray(a, dtype=np.float32)


_LEVELS = {"1": 2, "L": 256, "LA": 256, "P": 256, "PA": 256, "RGB": 256, "RGBA": 256, "CMYK": 256, "YCbCr": 256,
           "I;16": 65536, "I;16B": 65536, "I;16L": 65536, "I;16N": 65536}  # Pillow modes; "I", "F": 32 bits


def height_format(path: str | os.PathLike) -> tuple[int | None, int, bool]:
    """What a height map file (one :func:`read_height` took) stores: ``(levels, channels, colour)``: its number of
    grey levels (None for float or 32-bit samples), its colour channels (1 or 3; alpha not counted), and whether
    those channels differ anywhere (a photo, not grey saved as RGB)."""
    path = Path(path)
    with _quiet_decoders():
        if _is_tiff(path):
            a = _read_tiff(path, MAX_PIXELS)
            levels = None if a.dtype.kind == "f" or a.dtype.itemsize > 2 else 2 ** (8 * a.dtype.itemsize)
        else:
            with Image.open(path) as img:
                levels = _LEVELS.get(img.mode)
                a = np.asarray(img.convert("RGB")) if img.mode not in ("1", "L", "I", "F") and not \
                    img.mode.startswith("I;16") else np.asarray(img)
    channels = 3 if a.ndim == 3 and a.shape[-1] >= 3 else 1
    colour = channels == 3 and bool(np.any(a[..., 0] != a[..., 1]) or np.any(a[..., 1] != a[..., 2]))
    return levels, channels, colour


# --------------------------------------------------------------------------------------------- writing

def _to_uint8(img: np.ndarray) -> np.ndarray:
    return (np.clip(np.nan_to_num(np.asarray(img, dtype=np.float32)), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


# zlib level of the PNGs written (lossless at any level): 3 encodes a make's PNGs several times faster than
# Pillow's default 6, for files a little larger (bench/README.md, "Tuning record": PNG_LEVEL).
PNG_LEVEL = 3


def write_png(path: str | os.PathLike, img: np.ndarray) -> Path:
    """Write a float picture in [0, 1], grey (H, W) or RGB (H, W, 3), as an 8-bit PNG."""
    u8 = _to_uint8(img)
    if u8.ndim not in (2, 3):
        raise ValueError(f"a picture is (H, W) or (H, W, 3), got {u8.shape}")
    with atomic_path(path) as tmp:
        Image.fromarray(u8).save(tmp, format="PNG", compress_level=PNG_LEVEL)
    return Path(path)


def height_scale(h: np.ndarray) -> dict:
    """The mapping from 16-bit grey levels back to heights: ``height = min + level * per_level``."""
    lo, hi = float(np.min(h)), float(np.max(h))
    return {"min": lo, "max": hi, "per_level": (hi - lo) / 65535.0, "units": "pixel"}


def write_height_png16(path: str | os.PathLike, h: np.ndarray, *, sidecar: bool = True) -> dict:
    """Write heights as a 16-bit grey PNG spanning min..max; returns (and writes beside it) the scale."""
    h = np.asarray(h, dtype=np.float64)
    if not np.all(np.isfinite(h)):
        raise ValueError("heights hold NaN or infinite values")
    scale = height_scale(h)
    span = scale["max"] - scale["min"]
    levels = np.zeros(h.shape, np.uint16) if span <= 0 else np.round((h - scale["min"]) / span * 65535).astype(np.uint16)
    with atomic_path(path) as tmp:
        Image.fromarray(levels).save(tmp, format="PNG", compress_level=PNG_LEVEL)
    if sidecar:
        write_json(Path(path).with_suffix(".json"), scale)
    return scale


def write_height_tiff(path: str | os.PathLike, h: np.ndarray) -> Path:
    """Write heights as a single-channel float32 TIFF (what CNC and GIS tools import)."""
    import tifffile

    with atomic_path(path) as tmp:
        tifffile.imwrite(tmp, np.asarray(h, dtype=np.float32), compression="zlib")
    return Path(path)
