"""One frame, from a validated scene to its files: the stage registry (which frame stages a scene
wants), the one frame pipeline (:func:`lenssim.frame.pipeline.render_frame`, which every entry
point calls), the truth, the frame result, projection through the full lens model and the writer.
"""
