# Topic map for a vehicle recorded with its own drivers (an Ouster OS1, a compressed
# camera, a wheel-odometry node without a steering topic, RTK poses as ground truth):
#   localizer run drive.mcap --topics docs/examples/topics_ouster_vehicle.yaml --map MAP -o OUT
# The keys are described in localizer/io/ros2/topics.py and docs/ros2.md.
imu:
  topic: /ouster/imu                 # sensor_msgs/Imu; rotated into base_link by /tf_static
  frame: os_imu                      # overrides header.frame_id (some drivers leave it empty)
wheel_odometry:
  topic: /vehicle/odom               # nav_msgs/Odometry: speed = twist.twist.linear.x
steering: null                       # no JointState: steering = atan(yaw_rate * L / v)
wheelbase_m: 3.0
camera:
  image: /camera/image_raw/compressed   # sensor_msgs/CompressedImage (or Image rgb8/bgr8/mono8)
  info: /camera/camera_info
  frame: camera_optical_frame        # looked up on /tf_static from base_link
initial_pose: null                   # start from the first ground-truth pose (or --start)
ground_truth:
  topic: /rtk/odom                   # nav_msgs/Odometry or geometry_msgs/PoseStamped
frames:
  base: base_link
time_origin_ns: first                # the earliest mapped stamp, floored to a whole second
time_offsets_s:
  /camera/image_raw/compressed: -0.020   # the camera driver stamps 20 ms late
