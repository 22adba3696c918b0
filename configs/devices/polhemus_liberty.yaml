# Polhemus Liberty 240/8 electromagnetic tracker, as the paper used it (one sensor on the
# thumb, one on the index fingertip). Load with:
#   pointshape.io.tracker.load_device_config("configs/devices/polhemus_liberty.yaml")
# The pipeline step `read_tracker` reads it by default; its `units`, `sample_rate_hz` and
# `sensor_offset_m` parameters and `pointshape run --units` override the values here.
name: Polhemus Liberty 240/8
# Length unit the device writes: in (U0, the device default), cm (U1), or m.
units: in
# Output list O*,2,4,1: position (x y z), Euler angles (azimuth elevation roll, deg), CR LF.
# Other items: 7 quaternion (w x y z), 8 timestamp (ms), 9 frame count, 0 space.
output_list: [2, 4, 1]
# Frames per second when the file has no timestamps (the device runs at 240 Hz; the
# paper's recordings, and datasets/wine_bottle, are 15 Hz).
sample_rate_hz: 240
# Station number -> finger. Every station listed must be in a recording.
stations:
  1: thumb
  2: index
# Tracker frame -> world frame (metres). Identity: the world frame is the tracker's.
tracker2world:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
# Vector in the sensor frame from the sensor to the skin contact, metres (sensor +z points
# from the fingernail through the finger pad): e.g. [0, 0, 0.008] for a sensor 8 mm above
# the skin. null: no compensation, the sensor position is the point.
sensor_offset_m: null
