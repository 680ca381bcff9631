"""Boot entry of the mecanum_board firmware on the Pico: build the hardware layer and tick forever.

MicroPython runs main.py after boot.py at every reset. Any exception, and Ctrl-C from mpremote
before a re-flash, ends in braking all motors, so the wheels never keep the last duty.
"""
import time

import config
from board import MOTOR_COUNT, MotorBoard
from hal_rp2 import Rp2Hal


def run():
    hal = Rp2Hal(config)
    watchdog = None
    if config.HARDWARE_WATCHDOG_MS is not None:
        from machine import WDT
        watchdog = WDT(timeout=config.HARDWARE_WATCHDOG_MS)
    motor_board = MotorBoard(hal, config)
    try:
        while True:
            motor_board.tick()
            if watchdog is not None:
                watchdog.feed()
            # Yield to the USB stack; the control period (10 ms) is far above this.
            time.sleep_us(100)
    finally:
        for index in range(MOTOR_COUNT):
            hal.brake(index)


run()
