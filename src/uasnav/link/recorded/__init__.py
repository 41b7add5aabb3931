"""Recorded flights and photos, read: what ``uasnav locate`` and ``uasnav replay`` take in.

* :mod:`.photo`: a photo's pixels (size-capped from its header before decoding) and its camera
  from EXIF and DJI's XMP (``drone-dji``): focal length, gimbal angles, relative altitude, GPS.
* :mod:`.camera_csv`: the ``--camera`` CSV (one row per photo: intrinsics, gimbal angles, height,
  optional truth) for photos without that metadata.
* :mod:`.flight_log`: the typed record of a recorded flight (:class:`~.flight_log.FlightLog`:
  time-stamped channels of position, height, attitude, gimbal and velocity, interpolated at any
  moment) and :func:`~.read_log.read_flight_log`, which picks the reader by content:
  :mod:`.tlog` (MAVLink, QGroundControl / MAVProxy / the project's), :mod:`.ulog` (PX4),
  :mod:`.srt` (DJI video subtitles, and the project's ``camera.srt``), :mod:`.flight_csv`.
* :mod:`.video`: a video file's frames in order, with their times.

Units inside are SI (radians, metres); degrees only in the files' own fields and in the CSV
columns that say ``_deg``. Like the rest of :mod:`uasnav.link`, nothing here imports the
simulator, gymnasium or torch.
"""
