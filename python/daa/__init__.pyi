"""Type stubs of the daa package (the extension daa._daa re-exported)."""

import os
from typing import Any, Dict, Iterable, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
#: uint8, uint16 or float32, 2-D (height, width); any other dtype is a TypeError.
ImageArray = npt.NDArray[Any]
DTypeLike = npt.DTypeLike

BRIGHT: int  # 0: a bright-on-dark candidate (M+), polarity / kind field value
DARK: int  # 1: dark-on-bright (M-)
MOTION: int  # 2: a flow detection (kind field)
__version__: str

class Error(RuntimeError):
    """Every failure the C++ library reports (daa::Error); str() is its message."""

class InvalidArgument(Error, ValueError):
    """An argument outside its allowed range; the message names it, its value and the range."""

class Unsupported(Error):
    """The backend, device or build cannot do this."""

class DeviceError(Error):
    """The device failed (build log, lost device, runtime error)."""

class OutOfMemory(Error, MemoryError):
    """An allocation failed; the context stays usable."""

class IoError(Error):
    """A file could not be read or written."""

def version() -> str:
    """The library version, 'MAJOR.MINOR.PATCH'."""

def backends() -> list[dict[str, Any]]:
    """Every backend this build knows: [{'name', 'available', 'reason', 'devices': [{'name', 'vendor',
    'driver', 'type'}]}]."""

def descriptor_names() -> list[str]:
    """Names of the 19 K3 descriptor values, in SPEC order."""

class PipelineResult:
    """What Pipeline.run returns."""

    @property
    def candidates(self) -> np.ndarray:
        """Structured array x, y, response, polarity (0 bright, 1 dark)."""
    @property
    def fits(self) -> np.ndarray:
        """Structured array as Context.fit returns; fits[i] belongs to candidates[i]."""
    @property
    def times(self) -> dict[str, float]:
        """Per-stage wall-clock times, ms: upload_ms, morph_ms, select_ms, fit_ms, total_ms."""
    def __len__(self) -> int: ...

class Pipeline:
    """A K1 -> K2 -> K3 frame plan made by Context.pipeline()."""

    def run(self, frame: ImageArray, mask: Optional[ImageArray] = None) -> PipelineResult:
        """Runs one frame (shape and dtype as planned). mask: optional uint8, 0 = never a candidate."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def dtype(self) -> np.dtype: ...

class Context:
    """One backend on one device. Kernels take 2-D uint8/uint16/float32 arrays and return new arrays;
    calls release the GIL (contexts on different threads run in parallel; calls on one context are
    serialised)."""

    def __init__(self, spec: str = "auto") -> None:
        """Opens a backend: 'reference', 'halide', 'opencl', 'opencl:1', 'vulkan:llvmpipe', ...; 'auto'
        picks $DAA_BACKEND when set, else the fastest available backend."""
    @property
    def backend(self) -> str:
        """The backend's registry name."""
    @property
    def device(self) -> str:
        """The device's name, as `daa info` shows it."""
    @property
    def device_info(self) -> dict[str, str]:
        """name, vendor, driver, type."""
    @property
    def usable(self) -> bool: ...
    @property
    def memory(self) -> dict[str, int]:
        """Device bytes held now and at peak: {'current', 'peak'}."""
    def morph(self, img: ImageArray, w: int = 2) -> Tuple[np.ndarray, np.ndarray]:
        """K1: (bright, dark) = (M+, M-) of img, window 2w+1, each of img's dtype."""
    def select(
        self,
        response: ImageArray,
        polarity: str = "bright",
        threshold: float = 0.02,
        radius: int = 7,
        max_count: int = 1000,
        mask: Optional[ImageArray] = None,
    ) -> np.ndarray:
        """K2: structured array x (int32), y (int32), response (float64, f(R)), in SPEC order."""
    def fit(
        self,
        img: ImageArray,
        at: Union[np.ndarray, Sequence[Tuple[int, int]]],
        r: int = 7,
        refine: int = 0,
        sigma_min: float = 0.5,
        sigma_step: float = 0.25,
        sigma_count: int = 15,
    ) -> np.ndarray:
        """K3: structured array x, y, descriptor (19,), sse, u0, v0, sigma_x_index, sigma_y_index. `at`:
        select()'s result (fields x, y) or an (n, 2) integer array of (x, y)."""
    def horn_schunck(
        self,
        i1: ImageArray,
        i2: ImageArray,
        alpha: float = 0.02,
        iterations: int = 100,
        variant: str = "gauss_seidel",
        omega: float = 1.9,
        init_u: Optional[np.ndarray] = None,
        init_v: Optional[np.ndarray] = None,
    ) -> Tuple[np.ndarray, np.ndarray]:
        """K4: (u, v) float32 flow from i1 to i2. variant: 'jacobi', 'gauss_seidel', 'sor',
        'gauss_seidel_lex' (reference only)."""
    def horn_schunck_pyramid(
        self,
        i1: ImageArray,
        i2: ImageArray,
        alpha: float = 0.0275,
        warps: int = 5,
        iterations: int = 40,
        variant: str = "gauss_seidel",
        omega: float = 1.9,
        levels: int = 0,
        presmooth: float = 0.8,
    ) -> Tuple[np.ndarray, np.ndarray]:
        """K5: coarse-to-fine Horn-Schunck with warping, (u, v) float32 from i1 to i2;
        daa.Unsupported on backends without K5."""
    def pipeline(
        self,
        width: int,
        height: int,
        dtype: DTypeLike = "uint8",
        w: int = 2,
        bright: bool = True,
        dark: bool = True,
        threshold: float = 0.02,
        radius: int = 7,
        max_count: int = 1000,
        r: int = 7,
        refine: int = 0,
        sigma_min: float = 0.5,
        sigma_step: float = 0.25,
        sigma_count: int = 15,
    ) -> Pipeline:
        """A K1 -> K2 -> K3 plan for frames of one size and dtype."""

class FrameDetections:
    """Everything a detector reports for one frame."""

    @property
    def frame(self) -> int: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def ms(self) -> float: ...
    @property
    def detections(self) -> np.ndarray:
        """Structured array: x, y, box_x, box_y, box_w, box_h, score, response, llr, track_id,
        track_length, stage, level (cascade scale-pyramid level), kind (0 bright, 1 dark, 2 motion),
        moving, above_horizon."""
    def to_json(self) -> str:
        """One JSON line, as `daa detect` writes it."""
    def __len__(self) -> int: ...

class CascadeDetector:
    """The three-stage cascade (K1/K2 candidates, K3 + SVM, tracker)."""

    def __init__(
        self,
        ctx: Context,
        model: Optional[PathLike] = None,
        threshold: float = 0.02,
        radius: int = 7,
        max_count: int = 200,
        w: int = 2,
        r: int = 7,
        use_horizon: bool = True,
        p_min: float = 0.0,
        min_track_length: int = 10,
        scales: int = 1,
        camera_motion: bool = True,
    ) -> None:
        """model: a trained stage 2 model (daa train), or None: stage 2 keeps every candidate.
        scales: levels of the scale pyramid stage 1 searches (1: the frame alone).
        camera_motion: stage 3 predicts targets with the frame's global shift (False: the
        paper's tracker)."""
    def process(self, frame: ImageArray) -> FrameDetections: ...
    @property
    def horizon(self) -> dict[str, Any]: ...
    @property
    def camera_shift(self) -> Tuple[float, float]:
        """The last frame's content shift (x, y) against the frame before, px (0 on the first)."""

class FlowDetector:
    """The optical-flow detector (IDAAS). The first frame has no detections."""

    def __init__(
        self,
        ctx: Context,
        alpha: float = 0.02,
        iterations: int = 60,
        downscale: int = 1,
        residual_px: float = 0.6,
        motion: str = "similarity",
        use_horizon: bool = True,
        min_area: int = 3,
        max_area: int = 2000,
        flow: str = "pyramid",
        pyramid_alpha: float | None = None,
        pyramid_iterations: int | None = None,
        warps: int = 5,
        levels: int = 0,
        max_elongation: float = 3.0,
        halo_ratio: float = 4.0,
    ) -> None: ...
    def process(self, frame: ImageArray) -> FrameDetections: ...
    @property
    def flow_used(self) -> str: ...
    @property
    def background_motion(self) -> list[float]: ...
    @property
    def horizon(self) -> dict[str, Any]: ...

class Scene:
    """A synthetic sequence made by synthesize()."""

    @property
    def frames(self) -> np.ndarray:
        """(frames, height, width) of the scene's dtype."""
    @property
    def truth(self) -> np.ndarray:
        """frame, id, x, y, sbr, polarity, shape, visible, in_frame, above_horizon, background."""
    @property
    def dead_pixels(self) -> list[Tuple[int, int]]: ...
    def write_truth(self, path: PathLike) -> None: ...
    def sky_mask(self, frame: int = 0) -> np.ndarray: ...
    def horizon_row(self, x: float, frame: int = 0) -> float: ...
    def background_flow(self, x: float, y: float) -> Tuple[float, float]: ...
    def __len__(self) -> int: ...

def synthesize(
    width: int = 4096,
    height: int = 3000,
    dtype: DTypeLike = "uint8",
    seed: int = 1,
    frames: int = 1,
    targets: int = 6,
    horizon: float = 0.8,
    horizon_tilt: float = 0.0,
    clouds: float = 0.5,
    noise: float = 0.004,
    dead_pixels: int = 8,
    camera_dx: float = 0.0,
    camera_dy: float = 0.0,
    camera_rotation: float = 0.0,
) -> Scene:
    """A deterministic synthetic sky sequence with small aircraft and ground truth (as `daa synth`)."""

def evaluate(
    detections: Iterable[FrameDetections], truth: PathLike, radius: float = 4.0, min_sbr: float = 0.0
) -> dict[str, Any]:
    """Scores detections against ground truth; returns what `daa eval --json` writes."""

def write_detections(path: PathLike, detections: Iterable[FrameDetections]) -> None: ...
def read_flo(path: PathLike) -> Tuple[np.ndarray, np.ndarray]: ...
def write_flo(path: PathLike, u: np.ndarray, v: np.ndarray) -> None: ...
def read_image(path: PathLike) -> np.ndarray: ...
def read_image_info(path: PathLike) -> Dict[str, Any]: ...
def write_image(path: PathLike, img: ImageArray) -> None: ...
