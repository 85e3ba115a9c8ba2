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
  plane, radius filter, FPFH + RANSAC + ICP cup pose (Open3D), one submodule per step.
- :mod:`~vismanip.vision.synthetic`: planar textures (markers, chessboards) rendered through a
  pinhole camera, for tests.
- :mod:`~vismanip.vision.ball_detector`: the monocular catcher's ball (lecture papers/000:
  HLS clustering, dynamic window, sub-pixel cone fit); :mod:`~vismanip.vision.color_markers`:
  HSV colour blobs.
- :mod:`~vismanip.vision.depth_blobs`: the thrown object in a depth image by its area
  (thesis papers/004, Ch. IV); :mod:`~vismanip.vision.motion_blur`: its velocity from the
  motion blur in one RGB frame (Ch. II); :mod:`~vismanip.vision.blur_synthetic`: blurred
  RGB-D test frames; :mod:`~vismanip.vision.self_filter`: the arm's own pixels in depth.
"""
