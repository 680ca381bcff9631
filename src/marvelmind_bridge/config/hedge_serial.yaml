# Parameters of the hedge_serial node (private namespace). Load with
#   <rosparam command="load" file="$(find marvelmind_bridge)/config/hedge_serial.yaml"/>
# inside the <node> element.

# Serial device of the hedgehog or modem. USB shows up as /dev/ttyACM*; a udev symlink such as
# /dev/marvelmind is steadier across replugs (see README: hedge_serial, bring-up).
port: /dev/ttyACM0
# Baud rate, bit/s. Ignored by the USB virtual COM port; on the hardware UART it must equal the
# Dashboard setting, whose factory default is 500 kbps (upstream hedge_rcv_bin defaults to 9600).
baud: 500000
# Also publish hedge_latency (std_msgs/Float64MultiArray [address, latency_s]) from the
# "time passed since ultrasound emission" field of every position packet.
publish_latency: false
# Pause between attempts to (re)open the port, s. Range [0.05, 60].
reconnect_interval_s: 1.0
# Period of the /diagnostics status, s. Range [0.1, 60].
diagnostics_period_s: 1.0
# Diagnostics turn WARN when the open port delivered no valid frame for this long, s. [0.1, 600].
stale_timeout_s: 2.0
# Acknowledge waypoint (0x4A/0x0201) requests so the device does not keep repeating them.
ack_waypoints: true
