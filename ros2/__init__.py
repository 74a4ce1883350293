"""`ftc-ros2`: the plant side of docs/PROTOCOL.md for real ROS 2 robots reached over Zenoh.

One process for a whole fleet: it turns each robot's `nav_msgs/msg/Odometry` into `RobotState`
and each `Command` into a `geometry_msgs/msg/Twist` (or `TwistStamped`) on the robot's
`cmd_vel`, in the key form of rmw_zenoh or of zenoh-bridge-ros2dds. See docs/ROS2.md.
"""
