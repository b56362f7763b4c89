"""The render: the engine set-up (variant, libLLVM, log), the Mitsuba scene built from a
:class:`~lenssim.scene.loader.Scene`, its per-frame values, the sensor's ray generation and the
:class:`~lenssim.rendering.renderer.Renderer` that holds the engine state and renders one radiance
image per request. It knows the physics packages' kernels (ray generation through a lens
system) but no frame stage and nothing of the outputs.

Importing this package imports neither drjit nor mitsuba; its modules do when they render.
"""
