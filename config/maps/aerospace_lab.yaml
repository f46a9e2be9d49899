# Column map for `stewart-emulator bag import LOG --map config/maps/aerospace_lab.yaml OUT`.
# A motion computer logging in aerospace axes (x forward, y right, z down) and lab units:
# time in milliseconds from a known start, commanded heave in mm and pitch in degrees, an
# accelerometer in g (standard gravity, 9.80665 m/s^2; it reads -1 g on z at rest: z is down)
# and a gyro in deg/s.
# See docs/import.md for every key.
format: csv                      # csv | parquet | hdf5 | mat (default: from the extension)
time:
  column: time_ms
  unit: ms                       # s | ms | us | ns | datetime (ISO 8601 text, timestamps)
  start: 2026-12-01T08:00:00Z    # time 0 of the column (omit when it is absolute); per file:
  # start: {file_name: 'check_(\d{8}_\d{6})', format: '%Y%m%d_%H%M%S'}   # or {header: ...}
  # zone: Europe/Berlin          # of times written without a zone (default UTC)
  # (bag import --start TIME overrides start)
setpoint:                        # -> /stewart/setpoint, PoseStamped in platform_neutral
  axes: aerospace                # rep103 (default) | aerospace: sway, heave, pitch, yaw flip
  columns:
    heave: {column: z_cmd_mm, unit: mm}
    pitch: {column: theta_cmd_deg, unit: deg}
imu:                             # -> /stewart/imu/data, sensor_msgs/Imu
  axes: aerospace
  frame_id: imu_link
  gravity: included              # specific force, as an accelerometer reads (default)
  columns:
    accel_x: {column: ax_g, unit: g}          # g = 9.80665 m/s^2; g_9.81 = 9.81
    accel_y: {column: ay_g, unit: g}
    accel_z: {column: az_g, unit: g}
    rate_x: {column: p_dps, unit: deg/s}
    rate_y: {column: q_dps, unit: deg/s}
    rate_z: {column: r_dps, unit: deg/s}
