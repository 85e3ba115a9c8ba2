"""Detectors on images and depth: markers, objects, point clouds.

Submodules are imported explicitly (``from vismanip.vision.aruco import ...``); this package
re-exports nothing, so that importing one detector does not pull in the others' dependencies.
In particular :mod:`vismanip.vision.pointcloud` is the only package that imports Open3D, and it
does so lazily.

- :mod:`~vismanip.vision.aruco`: ArUco detection (OpenCV class API), marker pose by IPPE,
  marker-to-marker distance and angle, cup centre (toss report eqs. 8-10), marker textures.
- :mod:`~vismanip.vision.cup_detector`: cup bounding boxes (YOLO file or HSV colour) and depth
  from box size (eqs. 11-12).
- :mod:`~vismanip.vision.pointcloud`: depth to points (eqs. 13-14), workspace crop, RANSAC
  plane, radius filter, FPFH + RANSAC + ICP cup pose (Open3D).
- :mod:`~vismanip.vision.synthetic`: planar textures (markers, chessboards) rendered through a
  pinhole camera, for tests.
"""
