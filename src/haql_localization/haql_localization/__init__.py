"""Monte Carlo localization (KLD-sampling particle filter, sonar beam model) core + nav2_amcl-style ROS 2 node."""
