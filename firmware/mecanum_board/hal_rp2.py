"""The Raspberry Pi Pico (RP2040) hardware behind board.py: PWM + direction pins, PIO encoders, serial.

MicroPython only (machine, rp2). Encoders: one PIO state machine per motor (all four on PIO0)
runs a quadrature decoder that keeps a 32-bit count in its Y register and pushes it to its RX
FIFO continuously, so no edge is ever lost to interrupt latency. The decoder is the state-table
scheme of the pico-examples quadrature_encoder program: the previous and the current A/B levels
form a 4-bit index into a jump table of 16 entries that must start at address 0 of the PIO's
instruction memory; padding the program to the full 32 instructions forces it there.
"""
import select
import sys
import time

import rp2
from machine import ADC, PWM, UART, Pin

ADC_REFERENCE_V = 3.3
# Bytes taken from the serial port per tick: enough for several V frames, bounded so that a
# flood of garbage cannot starve the control loop.
MAX_READ_BYTES_PER_TICK = 256


@rp2.asm_pio(in_shiftdir=rp2.PIO.SHIFT_LEFT, out_shiftdir=rp2.PIO.SHIFT_RIGHT)
def quadrature_decoder():
    # Jump table, index = (previous BA << 2) | current BA (A = in_base, B = in_base + 1).
    # A change of both channels at once is impossible for a working encoder and is not counted.
    jmp("update")       # 00 -> 00
    jmp("decrement")    # 00 -> 01
    jmp("increment")    # 00 -> 10
    jmp("update")       # 00 -> 11
    jmp("increment")    # 01 -> 00
    jmp("update")       # 01 -> 01
    jmp("update")       # 01 -> 10
    jmp("decrement")    # 01 -> 11
    jmp("decrement")    # 10 -> 00
    jmp("update")       # 10 -> 01
    jmp("update")       # 10 -> 10
    jmp("increment")    # 10 -> 11
    jmp("update")       # 11 -> 00
    jmp("increment")    # 11 -> 01
    jmp("decrement")    # 11 -> 10
    jmp("update")       # 11 -> 11
    label("decrement")
    jmp(y_dec, "update")            # y - 1; falls through to update when y was 0 (wraps)
    wrap_target()
    label("update")
    mov(isr, y)
    push(noblock)                   # the CPU drains the FIFO and keeps the newest value
    out(isr, 2)                     # the previous levels (kept in OSR) become the high bits...
    in_(pins, 2)                    # ...and the current levels the low bits of the index
    mov(osr, isr)
    mov(pc, isr)                    # jump into the table
    label("increment")
    mov(y, invert(y))               # PIO cannot add: y + 1 = ~(~y - 1)
    jmp(y_dec, "increment_done")
    label("increment_done")
    mov(y, invert(y))
    wrap()
    nop()                           # padding to 32 instructions: the table must load at 0
    nop()
    nop()
    nop()
    nop()
    nop()


class Rp2Hal:
    """The board.py HAL on the Pico, built from config.py's pin map."""

    def __init__(self, config):
        self._pwms = []
        self._dirs = []
        self._encoders = []
        for index, (pwm_pin, dir_pin, encoder_a_pin) in enumerate(config.MOTOR_PINS):
            pwm = PWM(Pin(pwm_pin))
            pwm.freq(config.PWM_FREQUENCY_HZ)
            pwm.duty_u16(0)
            self._pwms.append(pwm)
            self._dirs.append(Pin(dir_pin, Pin.OUT, value=0))
            channel_a = Pin(encoder_a_pin, Pin.IN, Pin.PULL_UP)
            Pin(encoder_a_pin + 1, Pin.IN, Pin.PULL_UP)
            state_machine = rp2.StateMachine(index, quadrature_decoder, in_base=channel_a)
            state_machine.active(1)
            self._encoders.append(state_machine)
        self._fault = None
        if config.DRIVER_FAULT_PIN is not None:
            self._fault = Pin(config.DRIVER_FAULT_PIN, Pin.IN, Pin.PULL_UP)
        self._supply = None
        if config.SUPPLY_ADC_PIN is not None:
            self._supply = ADC(Pin(config.SUPPLY_ADC_PIN))
            self._supply_scale = ADC_REFERENCE_V / 65535.0 * config.SUPPLY_DIVIDER_RATIO
            self._undervoltage_v = config.SUPPLY_UNDERVOLTAGE_V
        self._uart = None
        if config.SERIAL_LINK == 'uart':
            self._uart = UART(config.UART_ID, config.UART_BAUD, tx=Pin(config.UART_TX_PIN),
                              rx=Pin(config.UART_RX_PIN), txbuf=1024, rxbuf=1024)
        elif config.SERIAL_LINK == 'usb':
            self._poll = select.poll()
            self._poll.register(sys.stdin, select.POLLIN)
        else:
            raise ValueError("SERIAL_LINK must be 'usb' or 'uart', got %r" % config.SERIAL_LINK)

    def ticks_ms(self):
        return time.ticks_ms()

    def ticks_diff(self, newer, older):
        return time.ticks_diff(newer, older)

    def read_encoder(self, index):
        state_machine = self._encoders[index]
        # The FIFO holds old values (pushes stop while it is full): drop them, then the next
        # push, a few PIO cycles later, is the current count.
        for _ in range(state_machine.rx_fifo()):
            state_machine.get()
        return state_machine.get()

    def set_duty(self, index, duty):
        self._dirs[index].value(1 if duty >= 0 else 0)
        magnitude = duty if duty >= 0 else -duty
        self._pwms[index].duty_u16(int(min(magnitude, 1.0) * 65535))

    def brake(self, index):
        # PWM low on a PWM + DIR bridge (MDD10A, DRV8871-style) shorts the motor: a brake.
        self._pwms[index].duty_u16(0)

    def serial_read(self):
        if self._uart is not None:
            waiting = self._uart.any()
            if not waiting:
                return b''
            return self._uart.read(min(waiting, MAX_READ_BYTES_PER_TICK)) or b''
        data = bytearray()
        while len(data) < MAX_READ_BYTES_PER_TICK and self._poll.poll(0):
            data += sys.stdin.buffer.read(1)
        return bytes(data)

    def serial_write(self, data):
        if self._uart is not None:
            self._uart.write(data)
        else:
            sys.stdout.buffer.write(data)

    def driver_fault(self):
        return self._fault is not None and self._fault.value() == 0

    def supply_undervoltage(self):
        if self._supply is None:
            return False
        return self._supply.read_u16() * self._supply_scale < self._undervoltage_v
