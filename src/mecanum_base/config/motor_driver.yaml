# motor_driver: the serial motor board (geometry from config/robot.yaml).
port: /dev/mecanum_motor_board  # serial device (see the udev rule in README.md)
baud: 115200
encoder_ticks_per_rev: 1320.0   # encoder counts per wheel revolution (after the gearbox)
send_rate_hz: 20.0              # Hz, V frames (the board's heartbeat; board timeout 250 ms)
wheel_cmd_timeout_s: 0.3        # s, /wheel_cmd older than this -> zeros are sent
reconnect_period_s: 1.0         # s, between attempts to reopen a lost port
wheel_directions: [1, 1, 1, 1]  # motor polarity FL, FR, RL, RR: -1 for a motor that turns backwards
