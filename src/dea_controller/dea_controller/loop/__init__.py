"""What a controller does with each sample, without ROS: references, voltage map, closed loop."""
