"""The worked Marvelmind frames of NOTES.md section 5.11, verbatim, shared by the protocol
unit tests and the hedge_serial rostest (both import this file from the test directory)."""
FRAME_0011 = bytes.fromhex('ff 47 11 00 16 e8 03 00 00 d2 04 00 00 c9 fd ff ff 7a 03 00 00 02 05 '
                           '00 20 0c 00 37 5e')
FRAME_0081 = bytes.fromhex('ff 47 81 00 1a 7b 68 e5 cf 8b 01 00 00 d2 04 00 00 c9 fd ff ff 7a 03 '
                           '00 00 02 05 00 20 0c 00 8e 31')
FRAME_0001 = bytes.fromhex('ff 47 01 00 10 e8 03 00 00 7b 00 c7 ff 59 00 02 05 00 20 0c 00 df dd')
FRAME_0012 = bytes.fromhex('ff 47 12 00 1d 02 01 00 00 00 00 00 00 00 00 d0 07 00 00 00 02 88 13 '
                           '00 00 00 00 00 00 d0 07 00 00 00 11 84')
