"""Stage: R, the residual path tracer (ALGORITHM.md Part A.2, "residual"), host side of
``kernels/residual.cl``.

R traces its own jittered camera ray per pixel (RNG stream 5, independent of the eye pass) and
renders every path that E, D and V do not: v2 a surface joined straight to v1, or v1 and v2
separated by delta events. See the kernel's top comment for the exact rules. It does not read the
eye pass' buffers; ``eye`` supplies the camera buffer and the image size.

In a scene whose every shape is a null interface (a medium's boundary, as in fog-ball) R has no
path: every path from v1 either meets a medium point straight (V's) or a light (D's), and there is
no delta event or surface vertex to start another. R is then 0 exactly, and no kernel is launched.
"""
import numpy as np

from .stage import Black, PixelStage


class Residual(PixelStage):
    """``Residual(dctx, dscene, eye, samples=1)``; ``render(seed, pass_index)`` ->
    ``(image (H, W, 3) float32, nonfinite_count)``. ``samples``: paths per pixel and pass
    (averaged); R costs little next to V, and its caustic paths are noisy, so several per pass
    pay off."""

    def __init__(self, dctx, dscene, eye, samples=1):
        super().__init__(dctx, dscene, eye, "residual.cl", "residual")
        self.samples = int(samples)
        if self.samples < 1:
            raise ValueError("Residual: samples must be at least 1")
        self.empty = all(sh.bsdf.type == "null" for sh in dscene.scene.shapes)   # R is 0

    def render(self, seed, pass_index, samples=None):
        """The R image of pass ``pass_index`` and the number of NaN/Inf paths left out."""
        return self.wait(self.enqueue(seed, pass_index, samples))

    def enqueue(self, seed, pass_index, samples=None):
        """render() without waiting: a stage.Pending."""
        n = self.samples if samples is None else int(samples)
        if self.empty:
            return Black(self.eye.height, self.eye.width)
        return self._launch(self.eye.camera, np.uint32(seed), np.uint32(pass_index), np.int32(n))
