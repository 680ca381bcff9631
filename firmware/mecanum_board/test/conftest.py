"""Makes the firmware's modules importable by the tests as they are on the Pico: as top-level modules."""
import os
import sys

FIRMWARE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if FIRMWARE_DIR not in sys.path:
    sys.path.insert(0, FIRMWARE_DIR)
