"""Real photos and recorded flights through the agent's vision: ``uasnav locate``, ``uasnav replay``
and ``uasnav bench photos``.

* :mod:`.photo_cameras`: each photo's :class:`~uasnav.vision.rectified.CameraView` and truth, from
  its metadata (:mod:`uasnav.link.recorded.photo`) or the ``--camera`` CSV, all checked before
  anything runs.
* :mod:`.locate`: rectify, recognise (near a landmark or over the whole map) and place each
  photo's camera; ``locate.csv``, ``result.json`` and one footprint overlay per photo.
* :mod:`.bench_photos`: a folder of photos with truth, scored (right within 5 m, wrong, refused).
* :mod:`.replay`: a video and its telemetry through the navigator's recognition and evidence
  fusion, frame by frame, against the log's position.
* :mod:`.overlay`: the pictures.

They live in :mod:`uasnav.missions`, the layer that assembles the link (the readers), the vision
package and the agent's fusion, and owns the results-folder rules (``--out``).
"""
