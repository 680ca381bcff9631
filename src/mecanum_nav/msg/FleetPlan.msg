# A fleet robot's plan (issue 20, shared avoidance): the applied MPC prediction of one control
# step, published by mpc_dcbf on /fleet/plan_<address> (README "Shared avoidance").
Header header                    # stamp: the time of the step (of positions[0]); frame_id: the map frame
uint8 address                    # the robot's hedgehog address (the id the others' trackers give it)
float64 radius                   # [m] its robot radius
float64 period                   # [s] time between two positions (the controller's Ts)
geometry_msgs/Point[] positions  # [m] its planned centre at stamp + m period, m = 0 .. N (z = 0)
