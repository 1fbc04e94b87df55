"""ROS-free logic the nodes run: the move lifecycle, vetting, the plant driver."""
