"""daa-kernels for Python: the detect-and-avoid kernels (K1 morphology, K2 candidate
selection, K3 Gaussian fits, K4 Horn-Schunck flow) and the two detectors, on numpy arrays,
over every backend of the C++ library (reference, halide, opencl, vulkan, ...).

    import daa, numpy as np
    ctx = daa.Context("auto")
    bright, dark = ctx.morph(img, w=2)
    cands = ctx.select(bright, polarity="bright", threshold=0.02)
    fits = ctx.fit(img, cands, r=7)

Images are 2-D arrays of uint8, uint16 or float32 (never converted: another dtype is a
TypeError). Failures of the library raise daa.Error subclasses carrying its message.
Kernels release the GIL: contexts on different threads run in parallel.
"""

from ._daa import (  # noqa: F401  (the public API)
    BRIGHT,
    DARK,
    MOTION,
    CascadeDetector,
    Context,
    DeviceError,
    Error,
    FlowDetector,
    FrameDetections,
    InvalidArgument,
    IoError,
    OutOfMemory,
    Pipeline,
    PipelineResult,
    Scene,
    Unsupported,
    backends,
    descriptor_names,
    evaluate,
    read_flo,
    read_image,
    read_image_info,
    synthesize,
    version,
    write_detections,
    write_flo,
    write_image,
)

__version__ = version()

__all__ = [
    "BRIGHT", "DARK", "MOTION", "CascadeDetector", "Context", "DeviceError", "Error", "FlowDetector",
    "FrameDetections", "InvalidArgument", "IoError", "OutOfMemory", "Pipeline", "PipelineResult", "Scene",
    "Unsupported", "backends", "descriptor_names", "evaluate", "read_flo", "read_image", "read_image_info",
    "synthesize", "version", "write_detections", "write_flo", "write_image",
]
