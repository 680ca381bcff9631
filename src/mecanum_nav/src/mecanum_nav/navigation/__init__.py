"""The navigator: every decision of a navigating robot, ROS-free (see ``navigator.Navigator``).

``modes`` holds the typed modes and reasons, ``policy`` the obstacle-set policy (which obstacles
the planner, the controller and the goal checks see), ``navigator`` the supervisor that the
mpc_dcbf node, the offline simulator and campaigns call once per control period.
"""
