"""Aerial visual manipulation (papers/000, "Aerial Visual Manipulation"; the ARCAS bar grasp):
``aerial-moments`` (the lecture's image-moment task hierarchy, :mod:`.moments`) and
``aerial-pbvs`` (the experiment's position-based hierarchy, :mod:`.pbvs`), sharing the bar's
marker tracking (:mod:`.perception`) and the grasp's phases (:mod:`.common`)."""
