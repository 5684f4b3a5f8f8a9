"""ROS-free numerical core: numpy/scipy only, SI units."""
