"""Pin map, polarity and tuning of the mecanum_board firmware: the only file to edit per robot.

Motor order is always FL, FR, RL, RR, as in the host's V and E frames. Every value here is read
once at boot by board.MotorBoard (and by hal_rp2 for the pins); tests build variants of it with
board.config_with().
"""

FIRMWARE_VERSION = '1.0.0'
# The line protocol of src/mecanum_base/README.md, "Motor-board line protocol (for firmware)".
PROTOCOL_VERSION = '1'

# ---- wiring (Raspberry Pi Pico GPIO numbers) ---------------------------------------------------
# One H-bridge channel per motor driven as PWM + direction (e.g. Cytron MDD10A, or a TB6612 /
# DRV8833 with IN2 from an inverter): PWM_PIN carries the duty cycle, DIR_PIN selects the
# direction (high = the motor's positive direction unless MOTOR_INVERT says otherwise).
# ENCODER_A_PIN: channel A of the quadrature encoder; channel B MUST be on ENCODER_A_PIN + 1
# (the PIO program reads both channels as two consecutive input pins).
MOTOR_PINS = (
    # (pwm_pin, dir_pin, encoder_a_pin)      encoder B = encoder_a_pin + 1
    (2, 3, 10),    # FL
    (4, 5, 12),    # FR
    (6, 7, 14),    # RL
    (8, 9, 16),    # RR
)
PWM_FREQUENCY_HZ = 20000           # above hearing; most H-bridges accept up to 20-25 kHz
# Active-low fault output of the H-bridge(s) (wired-OR of all nFAULT/FF lines), None if absent.
DRIVER_FAULT_PIN = None
# The motor supply measured through a divider on an ADC pin; None disables the check.
SUPPLY_ADC_PIN = None              # e.g. 28 (ADC2)
SUPPLY_DIVIDER_RATIO = 11.0        # (R_top + R_bottom) / R_bottom, e.g. 100k / 10k
SUPPLY_UNDERVOLTAGE_V = 10.5       # below this, flag bit 2 (a 3S Li-ion pack near empty)

# ---- serial link -------------------------------------------------------------------------------
# 'usb': the Pico's USB CDC port (/dev/ttyACM0 on the host, baud rate irrelevant).
# 'uart': UART0 on GP0 (TX) / GP1 (RX) through a USB-serial adapter or the host's UART.
SERIAL_LINK = 'usb'
UART_ID = 0
UART_TX_PIN = 0
UART_RX_PIN = 1
UART_BAUD = 115200

# ---- polarity (see README.md, "Polarity check") ------------------------------------------------
# MOTOR_INVERT: -1 flips the direction pin of that motor, so that a positive speed command turns
# the motor in its positive direction. ENCODER_INVERT: -1 flips the sign of that motor's counts
# so that they increase while the motor turns in its positive direction. Both per motor FL, FR,
# RL, RR. The host's wheel_directions then maps motor directions to the robot's wheels.
MOTOR_INVERT = (1, 1, 1, 1)
ENCODER_INVERT = (1, 1, 1, 1)

# ---- encoders and motors -----------------------------------------------------------------------
# Counts per wheel revolution after x4 decoding and the gearbox: the host's
# encoder_ticks_per_rev must be the same number (11 PPR x 4 x 30:1 gearbox = 1320).
COUNTS_PER_REV = 1320.0
ENCODER_COUNTER_BITS = 32          # width of the hardware counter (the PIO's 32-bit Y register)
MAX_SPEED_RAD_S = 30.0             # commands are clipped to +-this (the motor's reach at full duty)

# ---- timing ------------------------------------------------------------------------------------
CONTROL_PERIOD_MS = 10             # speed PID rate: 100 Hz
REPORT_PERIOD_MS = 20              # E frames: 50 Hz, a multiple of CONTROL_PERIOD_MS
HEARTBEAT_TIMEOUT_MS = 250         # no valid V frame for this long -> brake, flag bit 0
ERROR_REPORT_MIN_INTERVAL_MS = 100  # at most 10 error reports/s, however much garbage arrives
SPEED_WINDOW_PERIODS = 4           # measured speed = counts over the last 4 control periods

# ---- speed PID (see README.md, "Tuning the PID") -----------------------------------------------
# duty = KF * target + KP * error + KI * integral(error) - KD * d(measured)/dt, clipped to
# +-DUTY_LIMIT. KF = 1 / (no-load speed at full duty) does most of the work; the PI part removes
# what load and supply sag leave.
PID_KF = 1.0 / 34.5                # duty per rad/s: a 12 V 330 rpm gearmotor reaches 34.5 rad/s
PID_KP = 0.03                      # duty per rad/s of error
PID_KI = 0.4                       # duty per rad of accumulated error
PID_KD = 0.0                       # duty per rad/s^2 (on the measurement: no kick on new targets)
DUTY_LIMIT = 1.0                   # lower it to cap the motor voltage (e.g. 6 V motors on 12 V)

# ---- safety net --------------------------------------------------------------------------------
# The RP2040's hardware watchdog resets the chip (all pins back to inputs: motors stop) when the
# main loop hangs for this long. Off by default because it also resets the board when mpremote
# interrupts main.py for a re-flash; turn it on once the robot is set up. None = off.
HARDWARE_WATCHDOG_MS = None
