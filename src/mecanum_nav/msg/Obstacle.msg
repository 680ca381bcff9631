# One circular obstacle in the plane, modelled on costmap_converter/ObstacleMsg
# (id, position, velocity, radius), plus the uncertainty of its position and a static flag.
# Frame: the header.frame_id of the enclosing ObstacleArray (normally "map").

# Track id. For obstacles tracked by Marvelmind it is the hedgehog address (1..254); static
# obstacles from parameters get ids from 1000 upward in the order they are configured.
uint32 id

# Centre of the obstacle at ObstacleArray.header.stamp [m]; z is ignored (planar problem).
geometry_msgs/Point position

# Velocity of the centre [m/s] (x, y; z ignored). Zero for static obstacles. The controller
# predicts the obstacle at constant velocity: o(k) = position + k * Ts * velocity.
geometry_msgs/Vector3 velocity

# Physical radius of the obstacle [m], before any inflation for uncertainty.
float64 radius

# Radius actually used by the controller [m]: radius plus the tracker's inflation for position
# uncertainty (equal to radius when no inflation is configured). Always >= radius.
float64 effective_radius

# Covariance of the (x, y) position, row-major 2 x 2 [m^2]: [xx, xy, yx, yy].
float64[4] position_covariance

# Covariance of the (vx, vy) velocity estimate, row-major 2 x 2 [m^2/s^2]: [xx, xy, yx, yy]
# (zeros for static obstacles). The controller grows the radius it predicts at step k with it.
float64[4] velocity_covariance

# True for obstacles that do not move (from parameters); false for tracked moving obstacles.
bool is_static

# Time of the last position fix of the obstacle's hedgehog (static obstacles: the array's stamp).
# Age = ObstacleArray.header.stamp - last_fix. A hedgehog silent for longer than the tracker's
# track_timeout_s is published as a still disc at its last fix whose effective_radius grows with
# the age (obstacle_tracker silent_growth_speed_m_s); mpc_dcbf holds once an age exceeds its
# silent_obstacle_timeout_s. Zero = not given (a publisher without this field): taken as fresh.
time last_fix
