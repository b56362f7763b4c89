"""Depth-of-field studies: DOF tables, blur measured from slanted edges, sweeps, contact
sheets, plots and the dolly zoom.

Modules (importing this package imports neither drjit nor mitsuba):

- :mod:`lenssim.dof.table`   near/far limits, hyperfocal distance, total DOF (photographers' formulas;
  a lens system's paraxial thick lens), each row's Airy diameter and diffraction-limited f-number
- :mod:`lenssim.dof.targets` slanted-edge targets of a scene and their edges in an image
- :mod:`lenssim.dof.measure` blur-disk diameter from an edge-spread function (ESF fit; with diffraction
  disk ⊗ Airy ⊗ pixel, the geometric part alone)
- :mod:`lenssim.dof.thick`   the paraxial thick-lens blur of a lens system (EFL, pupils, pupil magnification)
- :mod:`lenssim.dof.measurement` one target's measurement and its ``dof.csv`` row
- :mod:`lenssim.dof.study`   the sweep: render (through :mod:`lenssim.batch`), measure, ``dof.csv``
- :mod:`lenssim.dof.sheet`   contact sheet (labelled grid of frames)
- :mod:`lenssim.dof.plot`    ``dof.png``: measured blur vs depth over the thin-lens curves
- :mod:`lenssim.dof.dolly`   dolly zoom: focal length tied to distance, frames, GIF, measurement
"""
